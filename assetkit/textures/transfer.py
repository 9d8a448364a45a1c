"""Colour transfer from a face texture to a body texture: per-channel mean/std matching in CIELAB.

Why CIELAB (D65, from linear sRGB): its channels are close to perceptually uniform and nearly
decorrelated for skin (Reinhard et al., "Color Transfer between Images", IEEE CG&A 2001, use
the related lαβ space for the same reason), so matching each channel's mean and standard
deviation moves the body's tone and its variation to the face's without shifting hue, and the
result is measurable with ΔE2000 in the same space.

For each channel ``c`` in (L*, a*, b*)::

    scale_c  = std_face_c / std_body_c        (1 where the body channel is constant)
    offset_c = mean_face_c - scale_c * mean_body_c
    Lab'_c   = scale_c * Lab_c + offset_c     applied to every body pixel

so the body's masked mean becomes the face's exactly and its std the face's (before the
result is clipped to the encodable range and quantised).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

ADJUST_SPACE = "CIELAB-D65"  # the space adjustment parameters apply in (from linear sRGB)
_MIN_STD = 1e-6


def lab_transfer(
    face_mean: npt.ArrayLike, face_std: npt.ArrayLike, body_mean: npt.ArrayLike, body_std: npt.ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """``(scale, offset)`` per CIELAB channel, arrays broadcasting to (..., 3), float64."""
    fm, fs, bm, bs = (np.asarray(a, dtype=np.float64) for a in (face_mean, face_std, body_mean, body_std))
    scale = np.where(bs > _MIN_STD, fs / np.maximum(bs, _MIN_STD), 1.0)
    offset = fm - scale * bm
    return scale, offset


def apply_transfer(lab: np.ndarray, scale: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """``scale * lab + offset`` on CIELAB pixels (..., 3)."""
    return np.asarray(lab, dtype=np.float64) * scale + offset
