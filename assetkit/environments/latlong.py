"""Equirectangular (latlong) HDR maps: decoding through OpenImageIO, checks, and the
solid-angle-weighted lighting statistics the catalog stores so sampling never decodes.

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


def _check_path(path: Path) -> None:
    if path.is_dir():
        raise NotAFile("is a directory, expected an HDR map", path=path)
    suffix = path.suffix.lower()
    if suffix not in HDR_SUFFIXES + LDR_SUFFIXES:
        raise UnsupportedFormat(
            f"unsupported environment map format {path.suffix or '(no extension)'!r}; "
            "use OpenEXR (.exr) or Radiance (.hdr)",
            path=path,
        )
    size = require_regular(path, "environment map").st_size  # a FIFO would block OpenImageIO
    if size == 0:
        raise EmptyFile("map file is empty (0 bytes)", path=path)


def read_map(path: str | Path) -> tuple[MapHeader, np.ndarray]:
    """Decode the RGB channels of a latlong map: ``(header, pixels (H, W, 3) float32)``.

    Raises :class:`BadImage` for an LDR (integer) map, too few channels, a wrong aspect or size
    (checked from the header, before decoding), :class:`UnreadableFile` for a corrupt file.
    """
    path = Path(path)
    _check_path(path)
    oiio = _oiio()
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        msg = oiio.geterror().strip().splitlines()
        raise UnreadableFile(f"not a readable image ({msg[-1] if msg else 'OpenImageIO could not open it'})", path=path)
    try:
        spec = inp.spec()
        header = MapHeader(int(spec.width), int(spec.height), int(spec.nchannels), str(spec.format))
        check_header(header, path)
        # Decode in the file's own type (half for most EXRs: no conversion inside OpenImageIO,
        # about twice as fast) and widen to float32 in numpy.
        data = inp.read_image(0, 0, 0, 3, "half" if header.pixel_format == "half" else "float")
        if data is None or not hasattr(data, "shape") or data.size != header.width * header.height * 3:
            msg = (inp.geterror() or oiio.geterror() or "decoding failed").strip().splitlines()
            raise UnreadableFile(f"map data cannot be decoded, corrupt or truncated ({msg[-1]})", path=path)
    finally:
        inp.close()
    return header, np.asarray(data).astype(np.float32, copy=False).reshape(header.height, header.width, 3)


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


def check_texels(rgb: np.ndarray, path: Path | None = None, lum: np.ndarray | None = None) -> None:
    """:class:`BadImage` for NaN, Inf or negative texels (counted, with the first one's position).

    With ``lum`` (the map's :func:`luminance`) one pass is saved: a NaN or Inf in any channel
    makes its texel's luminance, and so the sum, non-finite."""
    finite = math.isfinite(float(lum.sum(dtype=np.float64))) if lum is not None else None
    if finite is None:
        lo, hi = float(rgb.min()), float(rgb.max())
        finite, nonneg = math.isfinite(lo) and math.isfinite(hi), lo >= 0
    else:
        nonneg = bool(finite) and float(rgb.min()) >= 0
    if finite and nonneg:
        return
    problems = []
    for what, bad in (("NaN", np.isnan(rgb)), ("infinite", np.isinf(rgb)), ("negative", rgb < 0)):
        count = int(np.count_nonzero(bad.any(axis=2)))
        if count:
            v, u = np.argwhere(bad.any(axis=2))[0]
            problems.append(f"{count:,} {what} texel(s) (first at row {v}, column {u})")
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


def compute_stats(rgb: np.ndarray, lum: np.ndarray | None = None) -> EnvStats:
    """:class:`EnvStats` of a checked map (H, W, 3) float32 (``lum``: its luminance, if known)."""
    h, w = rgb.shape[:2]
    lum = luminance(rgb) if lum is None else lum
    _, band, cos_band = row_geometry(h)
    dlon = 2 * np.pi / w
    row_sum = lum.sum(axis=1, dtype=np.float64)
    energy_total = float(row_sum @ band) * dlon
    illuminance = float(row_sum @ cos_band) * dlon
    upper = float(row_sum[: h // 2] @ band[: h // 2]) * dlon + (
        0.5 * float(row_sum[h // 2] * band[h // 2]) * dlon if h % 2 else 0.0
    )
    direction, share = _dominant(lum, band, dlon, energy_total)
    return EnvStats(
        mean_luminance=energy_total / (4 * np.pi),
        illuminance_up=illuminance,
        dominant_direction=direction,
        dominant_share=share,
        max_luminance=float(lum.max()),
        upper_share=upper / energy_total if energy_total > 0 else 0.0,
    )


def _dominant(lum: np.ndarray, band: np.ndarray, dlon: float, total: float) -> tuple[tuple[float, float, float], float]:
    """Energy-weighted direction and energy share of the brightest :data:`CONE_DEG` cone.

    The cone's axis starts at the centroid of the brightest block of a 32 x 64 grid (energy =
    Y dΩ, so a hot polar texel does not win by its tiny solid angle), then moves to the
    energy centroid inside the cone once. Only the texels the cone can reach are visited.
    """
    h, w = lum.shape
    if total <= 0:
        return (0.0, 1.0, 0.0), 0.0
    bh, bw = max(1, h // 32), max(1, w // 64)
    rows_b, cols_b = h // bh, w // bw
    weighted = lum[: rows_b * bh, : cols_b * bw].reshape(rows_b, bh, cols_b * bw) * band[: rows_b * bh].reshape(
        rows_b, bh, 1
    ).astype(np.float32)
    blocks = weighted.sum(axis=1).reshape(rows_b, cols_b, bw).sum(axis=2)
    bi, bj = np.unravel_index(int(np.argmax(blocks)), blocks.shape)
    axis = _centroid(lum, band, bi * bh, (bi + 1) * bh, np.arange(bj * bw, (bj + 1) * bw), None)[0]
    share = 0.0
    for _ in range(2):  # the second pass re-centres the cone on its own energy centroid
        axis = axis / (np.linalg.norm(axis) or 1.0)
        lat = math.asin(float(np.clip(axis[1], -1, 1)))
        lon = math.atan2(float(axis[0]), float(axis[2]))
        reach = math.radians(CONE_DEG) + 2 * math.pi / h  # plus a texel's diagonal, so no edge texel is missed
        v0 = max(0, int(math.floor((0.5 - (lat + reach) / math.pi) * h)))
        v1 = min(h, int(math.ceil((0.5 - (lat - reach) / math.pi) * h)) + 1)
        c = math.cos(lat)
        if c > math.sin(reach) and v0 > 0 and v1 < h:  # the cone spans a longitude window (no pole inside)
            half = math.asin(math.sin(reach) / c) + 2 * math.pi / w
            u_mid = (0.5 - lon / (2 * math.pi)) * w - 0.5
            cols = np.arange(int(math.floor(u_mid - half / dlon)), int(math.ceil(u_mid + half / dlon)) + 1) % w
            cols = np.unique(cols)
        else:
            cols = np.arange(w)
        centroid, e_in = _centroid(lum, band, v0, v1, cols, axis)
        share = e_in * dlon / total
        if not np.any(centroid):
            break
        axis = centroid
    axis = axis / (np.linalg.norm(axis) or 1.0)
    return (float(axis[0]), float(axis[1]), float(axis[2])), share


def _centroid(lum, band, v0: int, v1: int, cols: np.ndarray, axis) -> tuple[np.ndarray, float]:
    """Energy-weighted direction sum over rows ``[v0, v1)`` x ``cols`` (inside the cone around
    ``axis`` if given) and that energy per unit longitude."""
    h, w = lum.shape
    d = directions(np.arange(v0, v1)[:, None], cols[None, :], h, w)
    e = lum[v0:v1][:, cols].astype(np.float64) * band[v0:v1, None]
    if axis is not None:
        e = e * (d @ axis >= math.cos(math.radians(CONE_DEG)))
    return (d * e[..., None]).sum(axis=(0, 1)), float(e.sum())


def check_not_black(stats: EnvStats, path: Path | None = None) -> None:
    if not stats.mean_luminance > BLACK_LUMINANCE:
        raise BadImage(f"map is black (mean luminance {stats.mean_luminance:.3g}); it would light nothing", path=path)


def tone_map(rgb: np.ndarray, size: tuple[int, int] = THUMB_SIZE) -> np.ndarray:
    """A (h, w, 3) uint8 sRGB preview: block-averaged to ``size`` (width, height), exposed so
    the mean luminance maps to 0.18, then Reinhard ``x / (1 + x)`` and the sRGB curve."""
    h, w = rgb.shape[:2]
    tw, th = size
    fy, fx = max(1, h // th), max(1, w // tw)
    # Average a 4 x 4 grid of texels per thumbnail pixel (not all fy x fx): a preview, and 16x
    # cheaper on a 2K map; anything a texel or more across (a sun) still shows.
    sy, sx = max(1, fy // 4), max(1, fx // 4)
    sub = rgb[: th * fy : sy, : tw * fx : sx]
    ky, kx = fy // sy, fx // sx
    rows = sub.reshape(th, ky, tw * kx, 3).sum(axis=1)  # contiguous sums: fast
    small = rows.reshape(th, tw, kx, 3).sum(axis=2).astype(np.float64) / (ky * kx)
    mean = float((small @ LUMA.astype(np.float64)).mean())
    x = small * (0.18 / mean if mean > 0 else 1.0)
    x = x / (1.0 + x)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.clip(np.rint(srgb * 255), 0, 255).astype(np.uint8)


def write_png(path: str | Path, pixels: np.ndarray) -> None:
    """Write (h, w, 3) uint8 sRGB pixels as a PNG (the caller makes the write atomic)."""
    oiio = _oiio()
    h, w, c = pixels.shape
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), oiio.ImageSpec(w, h, c, "uint8")):
        raise UnreadableFile(f"cannot write the thumbnail ({oiio.geterror().strip()})", path=path)
    try:
        out.write_image(np.ascontiguousarray(pixels))
    finally:
        out.close()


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
