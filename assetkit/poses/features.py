"""Per-frame pose features for classification and weighting.

Input rows are 162-wide frame-store rows (layout.py); only body joints 1..21 (``BODY``,
63 values, axis-angle radians) are used, never the root orientation, so a pose's class does
not depend on which way the subject faces.
"""

from __future__ import annotations

import numpy as np

N_BODY = 21
_SMALL = 1e-3  # below this angle (radians) the series forms are exact to float32 precision


def body_features(body: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(body_6d(body), per-joint rotation angles (n, 21) in [0, pi], float32)`` from one norm
    pass: the classification pass over every frame needs both."""
    v = np.asarray(body, dtype=np.float32).reshape(-1, N_BODY, 3)
    t2 = np.einsum("njk,njk->nj", v, v)
    t = np.sqrt(t2)
    return _six_d(v, t2, t), _wrap(t)


def body_6d(body: np.ndarray) -> np.ndarray:
    """(n, 63) body axis-angle -> (n, 126) float32 continuous 6D features: per joint, the first
    two columns of its rotation matrix (column 0, then column 1).

    Raw axis-angle is discontinuous (a rotation near pi has two distant encodings); rotation
    matrices are not, and their first two columns determine them (Zhou et al., CVPR 2019).
    Computed entry by entry from ``R = cI + A[v]x + B vv^T`` with ``A = sin(t)/t`` and
    ``B = (1 - cos t)/t^2 = 2 sin^2(t/2) / t^2`` (no 3x3 temporaries, no cancellation near 0),
    in float32 like the frame store (half the memory traffic of float64), equal to
    ``matrix_to_6d(axis_angle_to_matrix(.))`` within float32 rounding.
    """
    v = np.asarray(body, dtype=np.float32).reshape(-1, N_BODY, 3)
    t2 = np.einsum("njk,njk->nj", v, v)
    return _six_d(v, t2, np.sqrt(t2))


def _six_d(v: np.ndarray, t2: np.ndarray, t: np.ndarray) -> np.ndarray:
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    small = t < _SMALL
    safe = np.where(small, np.float32(1.0), t)
    a = np.where(small, 1.0 - t2 / 6.0, np.sin(safe) / safe).astype(np.float32, copy=False)
    h = np.sin(0.5 * safe) / safe
    b = np.where(small, 0.5 - t2 / 24.0, 2.0 * h * h).astype(np.float32, copy=False)
    c = 1.0 - b * t2
    bx, by = b * x, b * y
    out = np.empty(v.shape[:-1] + (6,), dtype=np.float32)
    out[..., 0] = c + bx * x
    out[..., 1] = bx * y + a * z
    out[..., 2] = bx * z - a * y
    out[..., 3] = bx * y - a * z
    out[..., 4] = c + by * y
    out[..., 5] = by * z + a * x
    return out.reshape(-1, N_BODY * 6)


def _wrap(t: np.ndarray) -> np.ndarray:
    two_pi = np.asarray(2.0 * np.pi, dtype=t.dtype)
    t = np.mod(t, two_pi)
    return np.minimum(t, two_pi - t)


def rotation_angle(aa: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle -> (...,) rotation angle in [0, pi], radians.

    The vector's norm wrapped: ``0.1 - 2 pi`` along an axis is the same rotation as 0.1
    (angle 0.1), and ``pi + e`` is ``pi - e`` about the opposite axis; the 6D features treat
    such encodings alike, so interest must too.
    """
    aa = np.asarray(aa, dtype=np.float64)
    return _wrap(np.sqrt(np.einsum("...k,...k->...", aa, aa)))


def mean_joint_angle(body: np.ndarray) -> np.ndarray:
    """(n, 63) body axis-angle -> (n,) mean rotation angle over joints 1..21, each in [0, pi], radians."""
    body = np.asarray(body, dtype=np.float64).reshape(-1, N_BODY, 3)
    return rotation_angle(body).mean(axis=-1)


def tpose_features() -> np.ndarray:
    """(1, 126) features of the canonical T-pose: zero body pose, the SMPL rest pose."""
    return body_6d(np.zeros((1, 63)))
