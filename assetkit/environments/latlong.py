"""Equirectangular (latlong) HDR maps: decoding through OpenImageIO, header and texel checks,
the sphere's geometry and the :class:`EnvStats` the catalog stores so sampling never decodes
(measured by :mod:`.measure`).

Convention (OpenEXR's latlong environment maps, which ``UsdLux.DomeLight`` with
``inputs:texture:format = "latlong"`` follows): Y is up; the top row looks at +Y, the bottom
row at -Y; the centre column looks at +Z and longitude ``atan2(x, z)`` decreases to the right,
so the column at 1/4 of the width looks at +X and the one at 3/4 at -X. For texel row ``v``
(0 at the top) and column ``u`` of an ``H x W`` map::

    latitude  = pi * (0.5 - (v + 0.5) / H)          in (-pi/2, pi/2)
    longitude = 2 pi * (0.5 - (u + 0.5) / W)        in (-pi, pi)
    direction = (cos lat sin lon, sin lat, cos lat cos lon)

A texel of row ``v`` subtends ``(2 pi / W) (sin lat_top - sin lat_bottom)`` steradians (exact
for the band, summing to 4 pi). Luminance is Rec. 709 / sRGB-primaries ``Y = 0.2126 R +
0.7152 G + 0.0722 B`` of the linear values (the map's own units, e.g. cd/m² for calibrated
captures).
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BadImage, EmptyFile, NotAFile, UnreadableFile, UnsupportedFormat
from ..safe_io import require_regular
from .paths import HDR_SUFFIXES, LDR_SUFFIXES

LUMA = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
MIN_WIDTH = 256  # texels; below this a dome light is too blurry to light a body believably
MAX_TEXELS = 1 << 28  # 16K x 8K; larger maps would need several GiB as float
BLACK_LUMINANCE = 1e-6  # mean luminance at or below this is "black"
CONE_DEG = 10.0  # half-angle of the cone around the dominant direction (the sun and its glow)
DIRECTIONAL_SHARE = 0.2  # a map whose cone carries at least this share of the energy is "directional"
THUMB_SIZE = (128, 64)  # width, height of the tone-mapped thumbnail


@dataclass(frozen=True)
class EnvStats:
    """Lighting statistics of one map (all from the full-resolution texels).

    ``mean_luminance``: solid-angle-weighted mean of Y over the sphere, ``(1/4pi) ∫ Y dΩ``.
    ``illuminance_up``: ``∫ Y max(0, d·up) dΩ``, the illuminance on an up-facing surface
    (a uniform sky of luminance L gives ``pi L``). ``dominant_direction``: unit vector (Y up,
    the map's own frame before any rotation) of the energy-weighted mean direction inside the
    brightest :data:`CONE_DEG` cone; ``dominant_share``: the share of ``∫ Y dΩ`` inside that
    cone (a clear sky with a sun: most of it; overcast: about 1-3 %). ``max_luminance``: the
    brightest texel's Y. ``upper_share``: share of the energy above the horizon.
    """

    mean_luminance: float
    illuminance_up: float
    dominant_direction: tuple[float, float, float]
    dominant_share: float
    max_luminance: float
    upper_share: float

    @property
    def lighting(self) -> str:
        """``"directional"`` (a sun or a lamp dominates) or ``"diffuse"``."""
        return "directional" if self.dominant_share >= DIRECTIONAL_SHARE else "diffuse"

    def to_dict(self) -> dict:
        return {
            "mean_luminance": self.mean_luminance,
            "illuminance_up": self.illuminance_up,
            "dominant_direction": list(self.dominant_direction),
            "dominant_share": self.dominant_share,
            "max_luminance": self.max_luminance,
            "upper_share": self.upper_share,
            "lighting": self.lighting,
        }


@dataclass(frozen=True)
class MapHeader:
    width: int
    height: int
    channels: int
    pixel_format: str  # OpenImageIO base type: half, float, uint8, ...


def _oiio():
    import OpenImageIO as oiio

    return oiio


def _check_path(path: Path, named: Path) -> None:
    """``path`` is a regular, non-empty map file of a known suffix; errors name ``named``."""
    if path.is_dir():
        raise NotAFile("is a directory, expected an HDR map", path=named)
    suffix = path.suffix.lower()
    if suffix not in HDR_SUFFIXES + LDR_SUFFIXES:
        raise UnsupportedFormat(
            f"unsupported environment map format {path.suffix or '(no extension)'!r}; "
            "use OpenEXR (.exr) or Radiance (.hdr)",
            path=named,
        )
    size = require_regular(path, "environment map").st_size  # a FIFO would block OpenImageIO
    if size == 0:
        raise EmptyFile("map file is empty (0 bytes)", path=named)


def read_map(path: str | Path) -> tuple[MapHeader, np.ndarray]:
    """Decode the RGB channels of a latlong map: ``(header, pixels (H, W, 3) float32)``.

    Raises as :func:`decode_map` does."""
    header, data = decode_map(path)
    return header, data.astype(np.float32, copy=False)


def decode_map(path: str | Path) -> tuple[MapHeader, np.ndarray]:
    """Decode the RGB channels of a latlong map in the file's own type: ``(header, pixels
    (H, W, 3) float16 for a half EXR, else float32)``; half widens to float32 exactly.

    Raises as :class:`MapReader` does."""
    with MapReader(path) as reader:
        h = reader.header
        return h, reader.read(0, h.height)


class MapReader:
    """An open latlong map whose header passed :func:`check_header`; :meth:`blocks` decodes its
    RGB rows a block at a time in the file's own type (float16 for a half EXR, else float32):
    the same CPU as one whole-image read, and each block can be measured while in cache.

    Raises :class:`BadImage` for an LDR (integer) map, too few channels, a wrong aspect or size
    (from the header, before decoding), :class:`UnreadableFile` for a corrupt file; errors name
    ``named`` (the user's file, when ``path`` is a copy of it, e.g. in a version folder still
    under a temp name), OpenImageIO's own text included. Use as a context manager (closes the
    file)."""

    def __init__(self, path: str | Path, named: str | Path | None = None):
        self.path = Path(path)
        self.named = self.path if named is None else Path(named)  # the file errors name
        _check_path(self.path, self.named)
        self._oiio = _oiio()
        inp = self._oiio.ImageInput.open(str(self.path))
        if inp is None:
            msg = self._oiio_error(self._oiio.geterror())
            raise UnreadableFile(
                f"not a readable image ({msg[-1] if msg else 'OpenImageIO could not open it'})", path=self.named
            )
        self._inp = inp
        try:
            spec = inp.spec()
            self.header = MapHeader(int(spec.width), int(spec.height), int(spec.nchannels), str(spec.format))
            check_header(self.header, self.named)
        except BaseException:
            inp.close()
            raise
        # The file's own type (half for most EXRs): no conversion inside OpenImageIO, about
        # twice as fast; :mod:`.measure` widens it a block at a time.
        self._type = "half" if self.header.pixel_format == "half" else "float"
        self._tile_rows = int(spec.tile_height) if spec.tile_width > 0 else 0  # tiled files: bands of whole tiles
        self._x0, self._y0 = int(spec.x), int(spec.y)  # the data window's origin (rows are read in its coordinates)

    def read(self, r0: int, r1: int) -> np.ndarray:
        """Rows ``[r0, r1)`` of the data window: (r1 - r0, W, 3); for a tiled file ``r0`` and
        ``r1`` are multiples of the tile height or the image's edge."""
        w = self.header.width
        x0, y0 = self._x0, self._y0
        if self._tile_rows:
            data = self._inp.read_tiles(0, 0, x0, x0 + w, y0 + r0, y0 + r1, 0, 1, 0, 3, self._type)
        else:
            data = self._inp.read_scanlines(0, 0, y0 + r0, y0 + r1, 0, 0, 3, self._type)
        if data is None or not hasattr(data, "shape") or data.size != (r1 - r0) * w * 3:
            msg = self._oiio_error(self._inp.geterror() or self._oiio.geterror() or "decoding failed")
            raise UnreadableFile(f"map data cannot be decoded, corrupt or truncated ({msg[-1]})", path=self.named)
        return np.asarray(data).reshape(r1 - r0, w, 3)

    def _oiio_error(self, text: str) -> list[str]:
        """OpenImageIO's error ``text`` as lines, the file it opened named as :attr:`named`."""
        return text.replace(str(self.path), str(self.named)).strip().splitlines()

    def blocks(self, rows: int) -> Iterator[np.ndarray]:
        """The map top to bottom in blocks of ``rows`` rows (rounded up to whole tiles for a
        tiled file; the last block may be shorter)."""
        h = self.header.height
        if self._tile_rows:
            rows = -(-rows // self._tile_rows) * self._tile_rows
        for r0 in range(0, h, rows):
            yield self.read(r0, min(h, r0 + rows))

    def close(self) -> None:
        self._inp.close()

    def __enter__(self) -> MapReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def check_header(h: MapHeader, path: Path | None = None) -> None:
    """Floating-point data, at least RGB, 2:1 aspect, size in [:data:`MIN_WIDTH`, :data:`MAX_TEXELS`]."""
    if h.pixel_format not in ("half", "float", "double"):
        raise BadImage(
            f"{h.pixel_format} LDR map: environment maps must hold floating-point radiance "
            "(OpenEXR half/float or Radiance .hdr); an 8-bit image clips the sun and the sky",
            path=path,
        )
    if h.channels < 3:
        raise BadImage(f"map has {h.channels} channel(s); an environment map needs RGB", path=path)
    if h.width != 2 * h.height:
        raise BadImage(
            f"map is {h.width}x{h.height}; a latlong (equirectangular) map is twice as wide as high (2:1)", path=path
        )
    if h.width < MIN_WIDTH:
        raise BadImage(
            f"map is {h.width}x{h.height}; environment maps must be at least {MIN_WIDTH} texels wide", path=path
        )
    if h.width * h.height > MAX_TEXELS:
        raise BadImage(f"map is {h.width}x{h.height}; at most {MAX_TEXELS:,} texels are supported", path=path)


def check_texels(rgb: np.ndarray, path: Path | None = None) -> None:
    """:class:`BadImage` for NaN, Inf or negative texels of (H, W, 3) ``rgb`` (counted, with the
    first one's position); -0 is not negative."""
    lo, hi = float(rgb.min()), float(rgb.max())
    if math.isfinite(lo) and math.isfinite(hi) and lo >= 0:
        return
    bad = BadTexels()
    bad.add(rgb, 0)
    bad.raise_any(path)


class BadTexels:
    """NaN, infinite and negative texels counted block by block, with the first of each kind."""

    KINDS = ("NaN", "infinite", "negative")

    def __init__(self) -> None:
        self.counts = dict.fromkeys(self.KINDS, 0)
        self.first: dict[str, tuple[int, int]] = {}

    def add(self, rgb: np.ndarray, r0: int) -> None:
        """Count the bad texels of (n, W, 3) ``rgb``, the map's rows ``r0 ..``."""
        for what, bad in zip(self.KINDS, (np.isnan(rgb), np.isinf(rgb), rgb < 0), strict=True):
            texel = bad.any(axis=2)
            count = int(np.count_nonzero(texel))
            if count:
                self.counts[what] += count
                if what not in self.first:
                    v, u = np.argwhere(texel)[0]
                    self.first[what] = (r0 + int(v), int(u))

    def raise_any(self, path: Path | None = None) -> None:
        """:class:`BadImage` naming every kind found (nothing if none)."""
        problems = [
            f"{self.counts[k]:,} {k} texel(s) (first at row {self.first[k][0]}, column {self.first[k][1]})"
            for k in self.KINDS
            if self.counts[k]
        ]
        if problems:
            raise BadImage("map holds " + ", ".join(problems) + "; radiance must be finite and >= 0", path=path)


def row_geometry(height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row of a latlong map of ``height`` rows: ``(sin lat, band solid angle per unit of
    longitude, cosine-weighted band integral per unit longitude for the upper hemisphere)``.

    Multiplying the last two by ``2 pi / W`` gives a texel's solid angle and its
    ``∫ max(0, sin lat) dΩ``. Each (height,) float64.
    """
    edges = np.sin(np.pi * (0.5 - np.arange(height + 1) / height))  # sin of each band's top/bottom latitude
    band = edges[:-1] - edges[1:]
    top, bottom = np.clip(edges[:-1], 0, None), np.clip(edges[1:], 0, None)
    cos_band = 0.5 * (top**2 - bottom**2)
    centre = np.sin(np.pi * (0.5 - (np.arange(height) + 0.5) / height))
    return centre, band, cos_band


def directions(rows: np.ndarray, cols: np.ndarray, height: int, width: int) -> np.ndarray:
    """(..., 3) unit directions of texel centres ``(rows, cols)`` (broadcast; see the module docstring)."""
    rows, cols = np.broadcast_arrays(np.asarray(rows), np.asarray(cols))
    lat = np.pi * (0.5 - (rows + 0.5) / height)
    lon = 2 * np.pi * (0.5 - (cols + 0.5) / width)
    c = np.cos(lat)
    return np.stack([c * np.sin(lon), np.sin(lat), c * np.cos(lon)], axis=-1)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """(H, W) float32 Rec. 709 luminance of (H, W, 3) linear RGB."""
    return rgb @ LUMA


def check_not_black(stats: EnvStats, path: Path | None = None) -> None:
    if not stats.mean_luminance > BLACK_LUMINANCE:
        raise BadImage(f"map is black (mean luminance {stats.mean_luminance:.3g}); it would light nothing", path=path)


def png_bytes(pixels: np.ndarray) -> bytes:
    """PNG bytes of (h, w, 3) uint8 sRGB pixels: one IDAT, no filter, deflate level 1, no
    timestamp (same pixels, same bytes).

    Written by hand: about 0.1 ms for a thumbnail, against 1.2 ms for OpenImageIO's or
    Pillow's writer, whose adaptive filtering and level-6 deflate buy 1 KB."""
    h, w, c = pixels.shape
    rows = np.zeros((h, 1 + w * c), np.uint8)  # a 0 (no filter) byte before each row
    rows[:, 1:] = pixels.reshape(h, w * c)

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)  # 8-bit RGB, deflate, no interlace
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), 1))
        + chunk(b"IEND", b"")
    )


def write_png(path: str | Path, pixels: np.ndarray) -> None:
    """Write (h, w, 3) uint8 sRGB pixels as a PNG (:func:`png_bytes`; the caller makes the
    write atomic)."""
    path = Path(path)
    try:
        path.write_bytes(png_bytes(pixels))
    except OSError as exc:
        raise UnreadableFile(f"cannot write the thumbnail ({exc.strerror or exc})", path=path) from None


def write_map(path: str | Path, rgb: np.ndarray, pixel_format: str = "half") -> None:
    """Write (H, W, 3) float linear RGB as OpenEXR (``half``/``float``, zip) or Radiance ``.hdr``
    (the default library and the tests make their maps with it); same pixels, same bytes."""
    oiio = _oiio()
    h, w, c = rgb.shape
    path = Path(path)
    fmt = "float" if path.suffix.lower() == ".hdr" else pixel_format
    out = oiio.ImageOutput.create(str(path))
    spec = oiio.ImageSpec(w, h, c, fmt)
    if path.suffix.lower() == ".exr":
        spec.attribute("compression", "zip")
        spec.attribute("DateTime", "2000:01:01 00:00:00")  # fixed, else OpenEXR files differ by write time
    if out is None or not out.open(str(path), spec):
        raise UnreadableFile(f"cannot write the map ({oiio.geterror().strip()})", path=path)
    try:
        out.write_image(np.ascontiguousarray(rgb, dtype=np.float32))
    finally:
        out.close()
