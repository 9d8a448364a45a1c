"""Per-frame pose features for classification and weighting.

Input rows are 162-wide frame-store rows (layout.py); only body joints 1..21 (``BODY``,
63 values, axis-angle radians) are used, never the root orientation, so a pose's class does
not depend on which way the subject faces.
"""

from __future__ import annotations

import numpy as np

N_BODY = 21
_SMALL = 1e-4  # below this angle (radians) the series forms are exact to float64 precision


def body_6d(body: np.ndarray) -> np.ndarray:
    """(n, 63) body axis-angle -> (n, 126) float32 continuous 6D features: per joint, the first
    two columns of its rotation matrix (column 0, then column 1).

    Raw axis-angle is discontinuous (a rotation near pi has two distant encodings); rotation
    matrices are not, and their first two columns determine them (Zhou et al., CVPR 2019).
    Computed entry by entry from ``R = cI + A[v]x + B vv^T`` with ``A = sin(t)/t`` and
    ``B = (1 - cos t)/t^2`` (no 3x3 temporaries), equal to
    ``matrix_to_6d(axis_angle_to_matrix(.))`` within float32 rounding.
    """
    v = np.asarray(body, dtype=np.float64).reshape(-1, N_BODY, 3)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    t2 = x * x + y * y + z * z
    t = np.sqrt(t2)
    small = t < _SMALL
    safe = np.where(small, 1.0, t)
    a = np.where(small, 1.0 - t2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - t2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    c = 1.0 - b * t2
    out = np.empty(v.shape[:-1] + (6,), dtype=np.float32)
    out[..., 0] = c + b * x * x
    out[..., 1] = b * x * y + a * z
    out[..., 2] = b * x * z - a * y
    out[..., 3] = b * x * y - a * z
    out[..., 4] = c + b * y * y
    out[..., 5] = b * y * z + a * x
    return out.reshape(-1, N_BODY * 6)


def rotation_angle(aa: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle -> (...,) rotation angle in [0, pi], radians.

    The vector's norm wrapped: ``0.1 - 2 pi`` along an axis is the same rotation as 0.1
    (angle 0.1), and ``pi + e`` is ``pi - e`` about the opposite axis; the 6D features treat
    such encodings alike, so interest must too.
    """
    t = np.mod(np.linalg.norm(np.asarray(aa, dtype=np.float64), axis=-1), 2.0 * np.pi)
    return np.minimum(t, 2.0 * np.pi - t)


def mean_joint_angle(body: np.ndarray) -> np.ndarray:
    """(n, 63) body axis-angle -> (n,) mean rotation angle over joints 1..21, each in [0, pi], radians."""
    body = np.asarray(body, dtype=np.float64).reshape(-1, N_BODY, 3)
    return rotation_angle(body).mean(axis=-1)


def tpose_features() -> np.ndarray:
    """(1, 126) features of the canonical T-pose: zero body pose, the SMPL rest pose."""
    return body_6d(np.zeros((1, 63)))
