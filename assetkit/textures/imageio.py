"""Image I/O for texture maps, all through OpenImageIO.

Reads are chunked by scanlines so an 8K map never sits in memory as float: statistics use a
regular strided subsample of the pixels (every ``step``-th row and column, ``step`` chosen so
at most :data:`STATS_MAX_PIXELS` pixels are kept), which is an unbiased sample of the masked
mean and spread. Baking streams the full image through in row chunks.

Colour space by map role: only an albedo carries colour. Its encoding comes from the file's
``oiio:ColorSpace`` metadata when that names sRGB or a linear space, otherwise from the pixel
format (8/16-bit integer -> sRGB-encoded, half/float -> linear). OpenImageIO tags every 8-bit
PNG as sRGB, so data maps (normal, displacement, bump, mask) are always read as ``raw``
whatever their tag says.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BadImage, EmptyFile, UnreadableFile, UnsupportedFormat
from ..safe_io import require_regular

# Extensions assetkit reads (lower case) -> what the format is called in messages.
EXTENSIONS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".tif": "TIFF", ".tiff": "TIFF", ".exr": "OpenEXR"}
STATS_MAX_PIXELS = 1 << 18  # subsample size for statistics (~0.26 Mpx): standard error ~0.2% of the std
CHUNK_BYTES = (
    4 << 20
)  # rows per read chunk: at most this many bytes (cache-sized chunks decode faster than whole images)
COLOUR_MAP_ROLES = frozenset({"albedo"})

_FORMAT_BITS = {"uint8": 8, "uint16": 16, "half": 16, "float": 32, "uint32": 32, "int8": 8, "int16": 16}


@dataclass(frozen=True)
class ImageInfo:
    """Header facts of one map. ``colour_space`` is ``"sRGB"`` or ``"linear"`` for albedos and
    ``"raw"`` for data maps; ``pixel_format`` is OpenImageIO's base type name
    (``uint8``, ``uint16``, ``half``, ``float``)."""

    path: Path
    width: int
    height: int
    channels: int
    pixel_format: str
    bits: int
    colour_space: str
    alpha_channel: int  # -1 when there is none
    tagged_colour_space: str  # the file's own oiio:ColorSpace, "" if absent

    @property
    def is_float(self) -> bool:
        return self.pixel_format in ("half", "float", "double")


def _oiio():
    import OpenImageIO as oiio

    return oiio


def _classify_tag(tag: str) -> str:
    """``srgb`` | ``linear`` | ``""`` (unknown) for an ``oiio:ColorSpace`` value."""
    t = tag.lower()
    if "srgb" in t and "lin" not in t:
        return "sRGB"
    if t in ("linear", "scene_linear", "lin_srgb", "lin_rec709", "lin_rec709_scene") or t.startswith("lin_"):
        return "linear"
    return ""


def _check_file(path: Path) -> None:
    # Regular files only (safe_io): OpenImageIO would block for ever opening a FIFO named
    # like an image, and read /dev/zero until memory runs out.
    st = require_regular(path, "image file")
    ext = path.suffix.lower()
    if ext not in EXTENSIONS:
        raise UnsupportedFormat(
            f"unsupported image format {path.suffix or '(no extension)'!r}; "
            f"assetkit reads {', '.join(sorted(set(EXTENSIONS.values())))} ({' '.join(sorted(EXTENSIONS))})",
            path=path,
        )
    if st.st_size == 0:
        raise EmptyFile("image file is empty (0 bytes)", path=path)


def straight_alpha_config():
    """An OpenImageIO config spec asking for unassociated ("straight") alpha.

    By default OIIO premultiplies colour by alpha on read (and divides on write), so partly
    transparent texels of a PNG albedo would come back darkened and bias the skin-tone
    statistics; texture maps store straight alpha."""
    oiio = _oiio()
    cfg = oiio.ImageSpec()
    cfg.attribute("oiio:UnassociatedAlpha", 1)
    return cfg


def _open(path: Path):
    oiio = _oiio()
    _check_file(path)
    inp = oiio.ImageInput.open(str(path), straight_alpha_config())
    if inp is None:
        msg = oiio.geterror().strip().splitlines()
        raise UnreadableFile(f"not a readable image ({msg[-1] if msg else 'OpenImageIO could not open it'})", path=path)
    return inp


def _info_from_spec(path: Path, spec, role: str) -> ImageInfo:
    fmt = str(spec.format)
    tag = str(spec.getattribute("oiio:ColorSpace") or "")
    alpha = int(spec.alpha_channel)
    if role in COLOUR_MAP_ROLES:
        cs = _classify_tag(tag) or ("linear" if fmt in ("half", "float", "double") else "sRGB")
    else:
        cs = "raw"
    return ImageInfo(
        path=path,
        width=int(spec.width),
        height=int(spec.height),
        channels=int(spec.nchannels),
        pixel_format=fmt,
        bits=_FORMAT_BITS.get(fmt, 0),
        colour_space=cs,
        alpha_channel=alpha,
        tagged_colour_space=tag,
    )


def read_info(path: str | Path, role: str) -> ImageInfo:
    """The header of the map at ``path`` read for ``role`` (no pixels are decoded)."""
    path = Path(path)
    inp = _open(path)
    try:
        return _info_from_spec(path, inp.spec(), role)
    finally:
        inp.close()


def _read_dtype(info: ImageInfo) -> tuple[str, type]:
    # Integer maps are read in their own width (exact, cheap); float maps as float32.
    if info.pixel_format in ("uint8", "int8"):
        return "uint8", np.uint8
    if info.pixel_format in ("uint16", "int16", "uint32"):
        return "uint16", np.uint16
    return "float", np.float32


def iter_rows(
    path: str | Path, role: str, rows_per_chunk: int | None = None
) -> Iterator[tuple[ImageInfo, int, np.ndarray]]:
    """Yield ``(info, y0, pixels)`` chunks of whole scanlines (rows of tiles for tiled files),
    ``pixels`` (rows, W, C) in the file's integer type (uint8/uint16) or float32. Raises
    :class:`UnreadableFile` on decode errors (corrupt or truncated files)."""
    path = Path(path)
    inp = _open(path)
    try:
        spec = inp.spec()
        info = _info_from_spec(path, spec, role)
        if info.width <= 0 or info.height <= 0 or info.channels <= 0:
            raise BadImage(f"image has no pixels ({info.width}x{info.height}x{info.channels})", path=path)
        fmt, dtype = _read_dtype(info)
        row_bytes = info.width * info.channels * np.dtype(dtype).itemsize
        n = rows_per_chunk or max(1, CHUNK_BYTES // max(row_bytes, 1))
        tiled = spec.tile_width > 0 and spec.tile_height > 0
        if tiled:  # tiled TIFF/EXR: whole rows of tiles (scanline reads are refused on tiled EXR)
            n = max(spec.tile_height, n // spec.tile_height * spec.tile_height)
        for y0 in range(0, info.height, n):
            y1 = min(info.height, y0 + n)
            if tiled:
                data = inp.read_tiles(
                    0,
                    0,
                    spec.x,
                    spec.x + info.width,
                    spec.y + y0,
                    spec.y + y1,
                    spec.z,
                    spec.z + max(1, spec.depth),
                    0,
                    info.channels,
                    fmt,
                )
            else:
                data = inp.read_scanlines(0, 0, spec.y + y0, spec.y + y1, 0, 0, info.channels, fmt)
            if data is None or not hasattr(data, "shape") or data.size != (y1 - y0) * info.width * info.channels:
                msg = (inp.geterror() or _oiio().geterror() or "decoding failed").strip().splitlines()
                raise UnreadableFile(f"image data cannot be decoded, corrupt or truncated ({msg[-1]})", path=path)
            yield info, y0, np.asarray(data).reshape(y1 - y0, info.width, info.channels)
    finally:
        inp.close()


def stats_step(width: int, height: int, max_pixels: int = STATS_MAX_PIXELS) -> int:
    """Row/column stride so that a strided subsample keeps at most ``max_pixels`` pixels."""
    return max(1, math.ceil(math.sqrt(width * height / max_pixels)))


def read_subsampled(
    path: str | Path, role: str, step: int | None = None, max_pixels: int = STATS_MAX_PIXELS
) -> tuple[ImageInfo, np.ndarray, int]:
    """Every ``step``-th row and column of the map: ``(info, pixels (h, w, C), step)``.

    Pixels keep the file's type (uint8/uint16 or float32); memory stays bounded by one read
    chunk plus the subsample.
    """
    parts: list[np.ndarray] = []
    info: ImageInfo | None = None
    for info, y0, chunk in iter_rows(path, role):
        if step is None:
            step = stats_step(info.width, info.height, max_pixels)
        first = (-y0) % step  # first row in this chunk whose absolute index is a multiple of step
        parts.append(chunk[first::step, ::step].copy() if step > 1 else chunk)
    if info is None or step is None:  # iter_rows yields at least one chunk for any readable image
        raise BadImage("image has no rows", path=path)
    return info, np.concatenate(parts, axis=0), step


def read_full(path: str | Path, role: str) -> tuple[ImageInfo, np.ndarray]:
    """The whole map (H, W, C) in the file's integer type or float32 (small maps, tests)."""
    info, px, _ = read_subsampled(path, role, step=1)
    return info, px


def full_scale(pixels: np.ndarray) -> float:
    """The value of 1.0 in ``pixels``' type (255, 65535, or 1 for float data)."""
    return {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0}.get(pixels.dtype, 1.0)


def to_unit_float(pixels: np.ndarray) -> np.ndarray:
    """Encoded values as float32 in [0, 1] for integer types; float data passes unchanged."""
    if pixels.dtype == np.uint8:
        return pixels.astype(np.float32) * np.float32(1 / 255)
    if pixels.dtype == np.uint16:
        return pixels.astype(np.float32) * np.float32(1 / 65535)
    return pixels.astype(np.float32, copy=False)


def write_like(path: str | Path, pixels: np.ndarray, like: ImageInfo, extra_attrs: dict | None = None) -> None:
    """Write ``pixels`` (H, W, C), already in ``like``'s pixel type, with ``like``'s format,
    channel count and colour-space tag. The caller makes the write atomic."""
    oiio = _oiio()
    path = Path(path)
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, like.pixel_format)
    spec.attribute("oiio:UnassociatedAlpha", 1)  # values are straight alpha (see straight_alpha_config)
    if like.tagged_colour_space:
        spec.attribute("oiio:ColorSpace", like.tagged_colour_space)
    for k, v in (extra_attrs or {}).items():
        spec.attribute(k, v)
    out = oiio.ImageOutput.create(str(path))
    if out is None:
        raise UnsupportedFormat(f"OpenImageIO cannot write this format ({oiio.geterror().strip()})", path=path)
    if not out.open(str(path), spec):
        raise UnreadableFile(f"cannot open for writing ({out.geterror().strip()})", path=path)
    try:
        if not out.write_image(np.ascontiguousarray(pixels)):
            raise UnreadableFile(f"write failed ({out.geterror().strip()})", path=path)
    finally:
        out.close()
