"""The skin mask of an albedo: which pixels the skin-tone statistics are computed over.

Precedence: the set's own ``mask`` map; else the region mask given once per library
(``--face-mask`` / ``--body-mask``, stored in the library); else every pixel whose alpha is
above 0 (when the albedo has alpha) and that is not UV-gutter black. A mask map selects a
pixel where its first channel is above one half (of full scale).
"""

from __future__ import annotations

import numpy as np

GUTTER_BLACK = 2.0 / 255.0  # encoded value at or below which all of R, G, B count as unused UV space
# The same level in linear light (sRGB decoding of 2/255 is its linear segment, x / 12.92), for
# float albedos, which hold linear values: 2/255 linear would be ~23/255 encoded, dark skin.
GUTTER_BLACK_LINEAR = GUTTER_BLACK / 12.92


def gutter_threshold(full_scale: float, linear: bool) -> float:
    """The gutter-black level in the units of the pixels (encoded x full scale, or linear)."""
    return GUTTER_BLACK_LINEAR * full_scale if linear else GUTTER_BLACK * full_scale


MASK_THRESHOLD = 0.5


def mask_from_map(pixels_unit: np.ndarray) -> np.ndarray:
    """Boolean (h, w) mask from a mask map's pixels as unit floats (h, w, C)."""
    return pixels_unit[..., 0] > MASK_THRESHOLD


def resample_nearest(mask: np.ndarray, height: int, width: int, step: int, out_shape: tuple[int, int]) -> np.ndarray:
    """Sample a (Hm, Wm) mask at the pixel centres of a ``step``-strided subsample of an
    (height, width) image, by nearest neighbour in UV space; returns ``out_shape`` bool."""
    hm, wm = mask.shape
    ys = (np.arange(out_shape[0]) * step + 0.5) / height
    xs = (np.arange(out_shape[1]) * step + 0.5) / width
    iy = np.minimum((ys * hm).astype(np.int64), hm - 1)
    ix = np.minimum((xs * wm).astype(np.int64), wm - 1)
    return mask[np.ix_(iy, ix)]


def default_mask(albedo: np.ndarray, alpha_channel: int, full_scale: float = 1.0, linear: bool = False) -> np.ndarray:
    """Pixels with alpha > 0 (if there is alpha) that are not gutter black, (h, w) bool.

    ``albedo``: albedo values (h, w, C), encoded (``linear=False``) or linear light, 1.0 stored as
    ``full_scale`` (255 for uint8 pixels, so the test runs on the integers without a float copy).
    """
    keep = albedo[..., :3].max(axis=-1) > gutter_threshold(full_scale, linear)
    if 0 <= alpha_channel < albedo.shape[-1]:
        keep &= albedo[..., alpha_channel] > 0
    return keep
