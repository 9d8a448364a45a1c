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
    # Component planes (x, y, z, and the six outputs) as contiguous arrays: strided (..., 3)
    # views made every elementwise pass ~1.5x slower. Same operations, same float32 results.
    n = v.shape[0]
    flat = v.reshape(-1, 3)
    x, y, z = (np.ascontiguousarray(flat[:, k]) for k in range(3))
    t2, t = t2.reshape(-1), t.reshape(-1)
    small = t < _SMALL
    safe = np.where(small, np.float32(1.0), t)
    a = np.sin(safe)
    a /= safe
    h = np.multiply(safe, np.float32(0.5))
    np.sin(h, out=h)
    h /= safe
    b = np.multiply(h, h, out=h)
    b *= np.float32(2.0)
    if small.any():  # series forms (exact to float32 near 0, where sin(t)/t loses digits)
        a[small] = (1.0 - t2[small] / 6.0).astype(np.float32)
        b[small] = (0.5 - t2[small] / 24.0).astype(np.float32)
    c = b * t2
    np.subtract(np.float32(1.0), c, out=c)
    bx, by = b * x, b * y
    out = np.empty((6, x.size), dtype=np.float32)
    np.multiply(bx, x, out=out[0])
    out[0] += c
    az = a * z
    np.multiply(bx, y, out=out[1])
    out[3] = out[1]
    out[1] += az
    out[3] -= az
    np.multiply(bx, z, out=out[2])
    out[2] -= a * y
    np.multiply(by, y, out=out[4])
    out[4] += c
    np.multiply(by, z, out=out[5])
    out[5] += a * x
    return out.T.reshape(n, N_BODY * 6)


def _wrap(t: np.ndarray) -> np.ndarray:
    two_pi = np.asarray(2.0 * np.pi, dtype=t.dtype)
    if t.size and 0.0 <= t.min() and t.max() < 3.0:  # norms below pi (nearly all poses): already wrapped
        return t.copy()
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
