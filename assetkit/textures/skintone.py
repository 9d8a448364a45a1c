"""Skin-tone statistics of an albedo's skin pixels, every conversion through colour-science.

Conventions: RGB values are sRGB primaries (Rec. 709), D65 white. "Linear" means linear light
in [0, 1]; "sRGB-encoded" means the IEC 61966-2-1 transfer function applied. CIELAB is
computed from linear sRGB via CIE XYZ with the D65 white point of the CIE 1931 2° observer
(L* in 0..100). Angles are degrees.

Statistics (:class:`SkinToneStats`), over the mask pixels:

- ``mean_linear``/``std_linear``: per-channel mean and standard deviation in linear light;
- ``srgb8_mean``: ``mean_linear`` sRGB-encoded on the 0..255 scale (unrounded) — the colour
  the redmean ΔC compares;
- ``lab_mean``/``lab_std``: mean and std of the per-pixel CIELAB values (what the colour
  transfer matches, see :mod:`assetkit.textures.transfer`);
- ``ita_deg``: Individual Typology Angle ``atan2(L* - 50, b*) * 180 / pi`` of ``lab_mean``;
- ``monk``: Monk Skin Tone bucket 1..10, the swatch nearest to ``lab_mean`` by CIEDE2000.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import BadImage

# The 10 Monk Skin Tone (MST) swatches as published by Google with the scale (Monk, E. 2019;
# https://skintone.google/get-started, "MST swatches" sRGB hex values), MST 1 (lightest) .. 10.
MONK_SWATCHES_HEX = (
    "#f6ede4",
    "#f3e7db",
    "#f7ead0",
    "#eadaba",
    "#d7bd96",
    "#a07e56",
    "#825c43",
    "#604134",
    "#3a312a",
    "#292420",
)


def _colour():
    os.environ.setdefault("COLOUR_SCIENCE__FILTER_USAGE_WARNINGS", "True")
    import colour  # imported lazily: ~1 s

    return colour


def _srgb():
    return _colour().RGB_COLOURSPACES["sRGB"]


def _d65():
    return _colour().CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]


_LUTS: dict[int, np.ndarray] = {}


def decoding_lut(bits: int) -> np.ndarray:
    """Linear value (float32) of every code of a ``bits``-bit sRGB-encoded channel (8 or 16)."""
    if bits not in _LUTS:
        codes = np.arange(1 << bits, dtype=np.float64) / ((1 << bits) - 1)
        _LUTS[bits] = np.asarray(_colour().cctf_decoding(codes, function="sRGB"), dtype=np.float32)
    return _LUTS[bits]


def encoded_to_linear(pixels: np.ndarray, colour_space: str) -> np.ndarray:
    """Linear-light float32 RGB(A) from pixels of a map in ``colour_space`` ("sRGB" | "linear").

    Integer pixels go through a lookup table (one colour-science evaluation per code value, so
    an 8K map costs one gather, not a transcendental per pixel). Alpha is left linear.
    """
    ch = min(3, pixels.shape[-1])
    if pixels.dtype in (np.uint8, np.uint16):
        bits = 8 if pixels.dtype == np.uint8 else 16
        scale = np.float32(1.0 / ((1 << bits) - 1))
        out = pixels.astype(np.float32) * scale
        if colour_space == "sRGB":
            out[..., :ch] = decoding_lut(bits)[pixels[..., :ch]]
        return out
    out = pixels.astype(np.float32, copy=True)
    if colour_space == "sRGB":
        out[..., :ch] = _colour().cctf_decoding(np.clip(out[..., :ch], 0.0, None), function="sRGB")
    return out


def linear_to_encoded(linear: np.ndarray, colour_space: str) -> np.ndarray:
    """Inverse of :func:`encoded_to_linear` for RGB (float, unquantised, not clipped above 1)."""
    if colour_space == "sRGB":
        return np.asarray(_colour().cctf_encoding(np.clip(linear, 0.0, None), function="sRGB"), dtype=np.float64)
    return np.asarray(linear, dtype=np.float64)


def linear_to_lab(linear: np.ndarray) -> np.ndarray:
    """CIELAB (D65) of linear sRGB values, shape (..., 3) -> (..., 3) float64."""
    c = _colour()
    xyz = c.RGB_to_XYZ(np.asarray(linear, dtype=np.float64), _srgb(), apply_cctf_decoding=False)
    return c.XYZ_to_Lab(xyz, _d65())


def lab_to_linear(lab: np.ndarray) -> np.ndarray:
    """Linear sRGB of CIELAB (D65) values, (..., 3) float64 (may fall outside [0, 1])."""
    c = _colour()
    xyz = c.Lab_to_XYZ(np.asarray(lab, dtype=np.float64), _d65())
    return c.XYZ_to_RGB(xyz, _srgb(), apply_cctf_encoding=False)


def linear_to_srgb8(linear: np.ndarray) -> np.ndarray:
    """sRGB-encoded values on the 0..255 scale (float64, unrounded) of linear RGB (..., 3)."""
    return 255.0 * linear_to_encoded(np.clip(linear, 0.0, 1.0), "sRGB")


def monk_swatches_lab() -> np.ndarray:
    """CIELAB (D65) of the 10 MST swatches, (10, 3)."""
    rgb8 = np.array([[int(h[i : i + 2], 16) for i in (1, 3, 5)] for h in MONK_SWATCHES_HEX], dtype=np.float64)
    lin = _colour().cctf_decoding(rgb8 / 255.0, function="sRGB")
    return linear_to_lab(lin)


def monk_bucket(lab: np.ndarray) -> np.ndarray:
    """Monk Skin Tone bucket 1..10 (int) of CIELAB colours (..., 3): nearest swatch by CIEDE2000."""
    lab = np.asarray(lab, dtype=np.float64)
    sw = monk_swatches_lab()
    d = _colour().delta_E(lab[..., None, :], sw, method="CIE 2000")
    return (np.argmin(d, axis=-1) + 1).astype(np.int64)


def ita_degrees(lab: np.ndarray) -> np.ndarray:
    """Individual Typology Angle ``atan2(L* - 50, b*)`` in degrees, of CIELAB (..., 3)."""
    lab = np.asarray(lab, dtype=np.float64)
    return np.degrees(np.arctan2(lab[..., 0] - 50.0, lab[..., 2]))


@dataclass(frozen=True)
class SkinToneStats:
    """Skin-tone statistics of one albedo (see the module docstring for each field)."""

    mean_linear: tuple[float, float, float]
    std_linear: tuple[float, float, float]
    srgb8_mean: tuple[float, float, float]
    lab_mean: tuple[float, float, float]
    lab_std: tuple[float, float, float]
    ita_deg: float
    monk: int
    pixel_count: int  # skin pixels the statistics were computed over (after subsampling)

    def to_dict(self) -> dict:
        return asdict(self)


def _t(v) -> tuple[float, float, float]:
    return tuple(float(x) for x in v)  # type: ignore[return-value]


def skin_tone_stats(linear_rgb: np.ndarray) -> SkinToneStats:
    """Statistics of skin pixels given as linear sRGB, shape (N, 3), N >= 1."""
    px = np.asarray(linear_rgb, dtype=np.float64).reshape(-1, 3)
    if px.shape[0] == 0:
        raise BadImage("the skin mask selects no pixels")
    if not np.isfinite(px).all():
        raise BadImage("albedo holds NaN or Inf values on skin pixels")
    mean = px.mean(axis=0)
    std = px.std(axis=0)
    lab = linear_to_lab(px)
    lab_mean = lab.mean(axis=0)
    lab_std = lab.std(axis=0)
    return SkinToneStats(
        mean_linear=_t(mean),
        std_linear=_t(std),
        srgb8_mean=_t(linear_to_srgb8(mean)),
        lab_mean=_t(lab_mean),
        lab_std=_t(lab_std),
        ita_deg=float(ita_degrees(lab_mean)),
        monk=int(monk_bucket(lab_mean)),
        pixel_count=int(px.shape[0]),
    )
