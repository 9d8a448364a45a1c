"""Checks of a garment's image maps, read with OpenImageIO.

A garment folder holds one file per map, ``<role>.<ext>``: ``albedo``, ``displacement``,
``normal``, ``roughness``, ``metallic`` (required) and ``opacity`` (optional). Values are
read as float32 normalised to [0,1] for integer files (OIIO's convention); float files keep
their values.

Colour space is decided by role, not by the file's tag (OIIO tags every 8-bit PNG as sRGB,
including data maps): albedo is sRGB-encoded, every other map is raw data. A linear-float
albedo, or an explicit linear tag on one, is an error; an ICC profile on a data map is a
warning (it will be ignored).

Each ``check_*`` function returns a list of :class:`~.findings.Finding`, so QA can re-run
them on catalogued files.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BadImage, UnreadableFile
from ..safe_io import require_regular
from . import coverage as cov
from .findings import Finding, errors, finding
from .sidecar import Sidecar

REQUIRED_MAPS = ("albedo", "displacement", "normal", "roughness", "metallic")
OPTIONAL_MAPS = ("opacity",)
MAP_ROLES = REQUIRED_MAPS + OPTIONAL_MAPS
IMAGE_SUFFIXES = (".png", ".exr", ".tif", ".tiff", ".jpg", ".jpeg")
SCALAR_ROLES = ("displacement", "roughness", "metallic", "opacity")
# Role -> (colour space for USD's UsdUVTexture.sourceColorSpace).
COLOR_SPACES = {"albedo": "sRGB", **{r: "raw" for r in MAP_ROLES if r != "albedo"}}
MIN_RESOLUTION = cov.COVERAGE_SIZE
NORMAL_LENGTH_TOL = 0.1  # mean | |n| - 1 | above this: not a normal map (8-bit quantisation gives ~0.005)
CHANNEL_TOL = 1.0 / 255.0  # channels differing by less are "identical" (one code value)


@dataclass
class MapImage:
    """One decoded map. ``pixels``: float32 (h,w,C), integer files normalised to [0,1] — every
    ``step``-th row and column of the file (``width``/``height`` are the file's); ``bits``: 8 or
    16 for integer files, None for half/float; ``tag``: OIIO's colour-space tag;
    ``nonfinite``: NaN/Inf values counted over the whole file, not just the subsample."""

    role: str
    file: str
    width: int
    height: int
    channels: int
    format: str
    bits: int | None
    tag: str
    has_icc: bool
    alpha_channel: int
    pixels: np.ndarray
    step: int = 1
    nonfinite: int = 0


# Checks are statistics (range, unit normals, z sign, coverage at 64x64), so maps larger than
# this are checked on a strided subsample: a 4K float map decoded whole costs ~1.8 GB per asset.
CHECK_MAX_PIXELS = 1 << 20


_BITS = {"uint8": 8, "uint16": 16, "int8": 8, "int16": 16, "uint32": 32, "int32": 32}


def read_map(path: str | Path, role: str, max_pixels: int | None = None) -> MapImage:
    """Decode ``path`` with OpenImageIO; raise :class:`UnreadableFile` if it does not decode.

    With ``max_pixels``, a larger map is streamed in row chunks and only every ``step``-th row
    and column kept (memory bounded by one chunk); NaN/Inf are still counted over every pixel."""
    import OpenImageIO as oiio

    from ..textures.imageio import straight_alpha_config

    path = Path(path)
    require_regular(path, f"{role} map")  # a FIFO or device named like a map would block OpenImageIO
    _reject_signed(path, role)
    if max_pixels is not None:
        sub = _read_map_subsampled(path, role, max_pixels)
        if sub is not None:
            return sub
    inp = oiio.ImageInput.open(str(path), straight_alpha_config())  # opacity must not darken the maps
    if inp is None:
        msg = oiio.geterror().strip().splitlines()
        raise UnreadableFile(
            f"{role} map cannot be read as an image ({msg[-1] if msg else 'unknown format'})", path=path
        )
    try:
        spec = inp.spec()
        pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
        if pixels is None:
            msg = inp.geterror().strip().splitlines()
            raise UnreadableFile(f"{role} map pixels cannot be decoded ({msg[-1] if msg else 'truncated'})", path=path)
        fmt = str(spec.format)
        tag = spec.get_string_attribute("oiio:ColorSpace", "")
        has_icc = spec.getattribute("ICCProfile") is not None
        width, height, channels, alpha = spec.width, spec.height, spec.nchannels, spec.alpha_channel
    finally:
        inp.close()
    pixels = np.asarray(pixels, dtype=np.float32).reshape(height, width, channels)
    return MapImage(role, path.name, width, height, channels, fmt, _BITS.get(fmt), tag, has_icc, alpha, pixels)


def _reject_signed(path: Path, role: str) -> None:
    """Signed-integer maps (int8/int16/int32 TIFF) are refused: every decode here (normals as
    2v-1, unit ranges) assumes unsigned codes or floats, and a signed map would be misread."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        return  # read_map reports the decode error
    fmt = str(inp.spec().format)
    inp.close()
    if fmt in ("int8", "int16", "int32", "int64"):
        from ..errors import BadImage

        raise BadImage(f"{role} map stores signed integers ({fmt}); save it as unsigned 8/16-bit or float", path=path)


def _read_map_subsampled(path: Path, role: str, max_pixels: int) -> MapImage | None:
    """:func:`read_map` of a map over ``max_pixels`` as a strided subsample; None if it is small."""
    import OpenImageIO as oiio

    from ..errors import BadImage
    from ..textures import imageio as tio

    inp = oiio.ImageInput.open(str(path), tio.straight_alpha_config())
    if inp is None:
        return None  # let read_map report the decode error in its own words
    spec = inp.spec()
    fmt, tag = str(spec.format), spec.get_string_attribute("oiio:ColorSpace", "")
    has_icc = spec.getattribute("ICCProfile") is not None
    width, height, channels, alpha = spec.width, spec.height, spec.nchannels, spec.alpha_channel
    inp.close()
    if width * height <= max_pixels:
        return None
    step = tio.stats_step(width, height, max_pixels)
    parts, nonfinite = [], 0
    try:
        for _, y0, chunk in tio.iter_rows(path, role):
            if chunk.dtype.kind == "f":
                nonfinite += int(chunk.size - np.count_nonzero(np.isfinite(chunk)))
            parts.append(tio.to_unit_float(chunk[(-y0) % step :: step, ::step]))
    except BadImage as exc:
        raise UnreadableFile(f"{role} map pixels cannot be decoded ({exc.message})", path=path) from None
    pixels = np.concatenate(parts, axis=0).astype(np.float32)
    return MapImage(
        role, path.name, width, height, channels, fmt, _BITS.get(fmt), tag, has_icc, alpha, pixels, step, nonfinite
    )


def find_maps(folder: str | Path, asset_id: str = "") -> tuple[dict[str, Path], list[Finding]]:
    """Map files in an asset folder by role, and findings for missing or duplicated roles."""
    folder = Path(folder)
    found: dict[str, list[Path]] = {}
    for p in sorted(folder.iterdir()):
        if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES and p.stem.lower() in MAP_ROLES:
            found.setdefault(p.stem.lower(), []).append(p)
    findings = []
    for role in REQUIRED_MAPS:
        if role not in found:
            findings.append(
                finding(
                    "error",
                    "maps.present",
                    f"required {role} map is missing (expected {role}.png, .exr, .tif or .jpg)",
                    asset_id,
                )
            )
    for role, paths in found.items():
        if len(paths) > 1:
            findings.append(
                finding(
                    "error",
                    "maps.present",
                    f"{len(paths)} files for the {role} map ({', '.join(p.name for p in paths)}); keep one",
                    asset_id,
                )
            )
    return {r: ps[0] for r, ps in found.items() if len(ps) == 1}, findings


def _drop_opaque_alpha(img: MapImage) -> np.ndarray:
    """The colour channels, (H,W,C'): an alpha channel that is fully opaque is not content."""
    px = img.pixels
    if 0 <= img.alpha_channel < img.channels and np.all(px[..., img.alpha_channel] >= 1.0 - 1e-6):
        return np.delete(px, img.alpha_channel, axis=2)
    return px


def check_resolution(images: dict[str, MapImage], asset_id: str = "") -> list[Finding]:
    """All maps share one resolution of at least ``MIN_RESOLUTION`` on each side."""
    sizes = {r: (m.width, m.height) for r, m in images.items()}
    out = []
    if len(set(sizes.values())) > 1:
        listing = ", ".join(f"{images[r].file} {w}x{h}" for r, (w, h) in sorted(sizes.items()))
        out.append(finding("error", "maps.resolution", f"maps differ in resolution: {listing}", asset_id))
    for r, (w, h) in sorted(sizes.items()):
        if min(w, h) < MIN_RESOLUTION:
            out.append(
                finding(
                    "error",
                    "maps.resolution",
                    f"{w}x{h} is below the minimum {MIN_RESOLUTION}x{MIN_RESOLUTION}",
                    asset_id,
                    images[r].file,
                )
            )
    return out


def check_channels(img: MapImage, asset_id: str = "") -> list[Finding]:
    """Albedo RGB(A); normal RGB; scalar maps one channel or identical channels."""
    px = _drop_opaque_alpha(img)
    c = px.shape[2]
    bad = None
    if img.role == "albedo" and img.channels not in (3, 4):
        bad = f"albedo has {img.channels} channel(s); expected RGB or RGBA"
    elif img.role == "normal" and c != 3:
        bad = f"normal map has {img.channels} channel(s); expected RGB (x, y, z)"
    elif img.role in SCALAR_ROLES and c > 1:
        spread = float(np.ptp(px.astype(np.float64), axis=2).max())
        if spread > CHANNEL_TOL:
            bad = (
                f"{img.role} map has {c} different channels (up to {spread:.3f} apart); "
                "expected one channel (or identical channels)"
            )
    return [finding("error", "maps.channels", bad, asset_id, img.file)] if bad else []


def scalar(img: MapImage) -> np.ndarray:
    """The single channel of a scalar map, float32 (H,W)."""
    return _drop_opaque_alpha(img)[..., 0]


def check_finite(img: MapImage, asset_id: str = "") -> list[Finding]:
    if img.nonfinite or not np.isfinite(img.pixels).all():
        return [finding("error", "maps.finite", f"{img.role} map holds NaN or Inf values", asset_id, img.file)]
    return []


def check_displacement_depth(img: MapImage, asset_id: str = "") -> list[Finding]:
    """16-bit or float displacement; 8-bit is a warning (256 levels band on a lit surface)."""
    if img.bits is not None and img.bits < 16:
        return [
            finding(
                "warning",
                "maps.displacement_depth",
                f"displacement is {img.bits}-bit; use 16-bit or float to avoid visible banding",
                asset_id,
                img.file,
            )
        ]
    return []


def check_colour_space(img: MapImage, asset_id: str = "") -> list[Finding]:
    """Albedo must be sRGB-encoded (an integer file, not tagged linear); data maps are raw."""
    tag = img.tag.lower()
    if img.role == "albedo":
        if img.bits is None:
            return [
                finding(
                    "error",
                    "maps.colour_space",
                    f"albedo is stored as linear {img.format}; albedo must be an sRGB-encoded 8- or 16-bit image",
                    asset_id,
                    img.file,
                )
            ]
        if ("lin" in tag or "raw" in tag or "acescg" in tag) and "srgb" not in tag:
            return [
                finding(
                    "error",
                    "maps.colour_space",
                    f"albedo is tagged {img.tag!r}; albedo must be sRGB-encoded",
                    asset_id,
                    img.file,
                )
            ]
        return []
    if img.has_icc:
        return [
            finding(
                "warning",
                "maps.colour_space",
                f"{img.role} map carries an ICC profile; it is data and will be read raw (no colour conversion)",
                asset_id,
                img.file,
            )
        ]
    return []


def decode_normals(img: MapImage, convention: str) -> np.ndarray:
    """Tangent-space normals, float32 (H,W,3), OpenGL convention (+Y up): integer and [0,1]
    float files are decoded as ``2 v - 1``; float files with negative values are taken as
    already signed. DirectX maps have their green (y) channel negated."""
    px = _drop_opaque_alpha(img)[..., :3].astype(np.float32)
    if img.bits is not None or float(px.min()) >= 0.0:
        px = 2.0 * px - 1.0
    if convention == "directx":
        px[..., 1] *= -1.0
    return px


def check_normal_map(img: MapImage, convention: str, asset_id: str = "") -> list[Finding]:
    """Decodes to near-unit vectors with positive z on average (a flipped map has z < 0)."""
    n = decode_normals(img, convention).astype(np.float64)
    length_err = float(np.mean(np.abs(np.linalg.norm(n, axis=2) - 1.0)))
    if length_err > NORMAL_LENGTH_TOL:
        return [
            finding(
                "error",
                "maps.normal",
                f"normal map does not decode to unit vectors (mean | |n| - 1 | = "
                f"{length_err:.2f}); is it a normal map?",
                asset_id,
                img.file,
            )
        ]
    mean_z = float(n[..., 2].mean())
    if mean_z <= 0.0:
        return [
            finding(
                "error",
                "maps.normal",
                f"normal map has z <= 0 on average (mean z = {mean_z:.2f}): it is flipped or not a tangent-space map",
                asset_id,
                img.file,
            )
        ]
    return []


def check_unit_range(img: MapImage, asset_id: str = "") -> list[Finding]:
    """Roughness, metallic and opacity values lie in [0, 1] (only float files can leave it)."""
    px = scalar(img)
    lo, hi = float(px.min()), float(px.max())
    if lo < -1e-6 or hi > 1.0 + 1e-6:
        return [
            finding(
                "error",
                "maps.range",
                f"{img.role} values span [{lo:.3g}, {hi:.3g}]; expected [0, 1]",
                asset_id,
                img.file,
            )
        ]
    return []


@dataclass
class MapCheck:
    """Result of :func:`check_garment_maps`: all findings, the decoded maps and, when the maps
    are usable, the downsampled coverage (uint8 (S,S), see :mod:`.coverage`)."""

    findings: list[Finding]
    images: dict[str, MapImage]
    coverage: np.ndarray | None = None
    covered_share: float = 0.0

    @property
    def resolution(self) -> tuple[int, int]:
        m = next(iter(self.images.values()), None)
        return (m.width, m.height) if m else (0, 0)


def check_garment_maps(folder: str | Path, sidecar: Sidecar, asset_id: str = "") -> MapCheck:
    """Run every map check on a garment folder; never raises for bad files (they are findings)."""
    asset_id = asset_id or sidecar.asset_id
    paths, findings = find_maps(folder, asset_id)
    images: dict[str, MapImage] = {}
    for role, path in sorted(paths.items()):
        try:
            images[role] = read_map(path, role, max_pixels=CHECK_MAX_PIXELS)
        except (UnreadableFile, BadImage) as exc:
            findings.append(finding("error", "maps.readable", exc.message, asset_id, path.name))
    findings += check_resolution(images, asset_id)
    for role, img in sorted(images.items()):
        own = check_channels(img, asset_id) + check_finite(img, asset_id)
        findings += own
        findings += check_colour_space(img, asset_id)
        if own:
            continue  # value checks on a map with the wrong channels would only repeat the error
        if role == "displacement":
            findings += check_displacement_depth(img, asset_id)
        elif role == "normal":
            findings += check_normal_map(img, sidecar.normal_convention, asset_id)
        elif role in ("roughness", "metallic", "opacity"):
            findings += check_unit_range(img, asset_id)
    result = MapCheck(findings, images)
    if errors(findings) or "displacement" not in images:
        return result
    disp = images["displacement"]
    opacity = scalar(images["opacity"]) if "opacity" in images else None
    mask = cov.coverage_texels(
        scalar(disp), sidecar.displacement_midlevel, cov.displacement_tolerance(disp.bits), opacity
    )
    result.covered_share = float(mask.mean())
    if not mask.any():
        findings.append(
            finding(
                "error",
                "maps.coverage",
                "coverage is empty: displacement equals the midlevel "
                f"({sidecar.displacement_midlevel:g}) everywhere and no opacity is above 0",
                asset_id,
                disp.file,
            )
        )
        return result
    result.coverage = cov.downsample(mask)
    return result


def write_opengl_normal_map(src: str | Path, dst: str | Path) -> None:
    """Convert a DirectX normal map (+Y down) to OpenGL's +Y up by flipping its green channel,
    keeping the file's pixel format; written atomically. Catalog materials then use the
    standard UsdUVTexture decode (scale 2, bias -1), which validators require of 8-bit maps."""
    import OpenImageIO as oiio

    from ..atomic import atomic_path

    img = read_map(src, "normal")
    px = img.pixels.copy()
    signed = img.bits is None and float(px[..., :3].min()) < 0.0
    px[..., 1] = -px[..., 1] if signed else 1.0 - px[..., 1]
    dst = Path(dst)
    spec = oiio.ImageSpec(img.width, img.height, img.channels, oiio.TypeDesc(img.format))
    spec.attribute("oiio:UnassociatedAlpha", 1)
    with atomic_path(dst) as tmp:
        out = oiio.ImageOutput.create(str(dst))
        if out is None or not out.open(str(tmp), spec):
            raise BadImage(f"cannot write the converted normal map ({oiio.geterror()})", path=dst)
        ok = out.write_image(px)  # OIIO converts float to the file's format
        out.close()
        if not ok:
            raise BadImage("cannot write the converted normal map", path=dst)
