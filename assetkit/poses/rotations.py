"""Vectorised rotation conversions. Axis-angle vectors are radians, rotation axis times angle.

All functions take arrays of shape (..., 3) or (..., 3, 3) and broadcast over leading axes.
"""

from __future__ import annotations

import numpy as np

_SMALL = 1e-8


def axis_angle_to_matrix(aa: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: (..., 3) axis-angle -> (..., 3, 3) rotation matrices."""
    aa = np.asarray(aa, dtype=np.float64)
    theta = np.linalg.norm(aa, axis=-1, keepdims=True)
    small = theta < _SMALL
    axis = np.where(small, 0.0, aa / np.where(small, 1.0, theta))
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    zero = np.zeros_like(x)
    k = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=-1).reshape(aa.shape[:-1] + (3, 3))
    s = np.sin(theta)[..., None]
    c = (1.0 - np.cos(theta))[..., None]
    eye = np.broadcast_to(np.eye(3), k.shape)
    r = eye + s * k + c * (k @ k)
    # First-order term keeps tiny rotations accurate where the axis is ill-defined.
    tiny = np.stack(
        [zero, -aa[..., 2], aa[..., 1], aa[..., 2], zero, -aa[..., 0], -aa[..., 1], aa[..., 0], zero], axis=-1
    ).reshape(k.shape)
    return np.where(small[..., None], eye + tiny, r)


def matrix_to_axis_angle(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 3) axis-angle with angle in [0, pi]."""
    r = np.asarray(r, dtype=np.float64)
    cos = np.clip((np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(cos)
    v = np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]], axis=-1)
    sin = np.sin(theta)
    out = np.empty(r.shape[:-2] + (3,))
    regular = sin > 1e-6
    out[regular] = v[regular] * (theta[regular] / (2.0 * sin[regular]))[..., None]
    # Near 0: v/2 is the first-order axis-angle. Near pi: axis from the symmetric part.
    near0 = ~regular & (cos > 0)
    out[near0] = v[near0] / 2.0
    near_pi = ~regular & ~near0
    if near_pi.any():
        rp = r[near_pi]
        diag = np.clip((np.diagonal(rp, axis1=-2, axis2=-1) + 1.0) / 2.0, 0.0, None)
        axis = np.sqrt(diag)
        i = np.argmax(axis, axis=-1)
        rows = np.arange(rp.shape[0])
        # Fix signs relative to the largest component using the off-diagonal terms.
        ai = axis[rows, i]
        sym = (rp + np.swapaxes(rp, -1, -2)) / 4.0
        axis = sym[rows, i, :] / np.where(ai > 0, ai, 1.0)[..., None]
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        out[near_pi] = axis * theta[near_pi][..., None]
    return out


def matrix_to_6d(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 6): the first two columns (Zhou et al. 2019 continuous representation)."""
    return np.concatenate([r[..., :, 0], r[..., :, 1]], axis=-1)


def euler_yx_to_axis_angle(yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Axis-angle of ``R = R_y(yaw) @ R_x(pitch)`` (radians); shapes (...,) -> (..., 3)."""
    yaw = np.asarray(yaw, dtype=np.float64)
    pitch = np.asarray(pitch, dtype=np.float64)
    zero = np.zeros_like(yaw)
    ry = axis_angle_to_matrix(np.stack([zero, yaw, zero], axis=-1))
    rx = axis_angle_to_matrix(np.stack([pitch, zero, zero], axis=-1))
    return matrix_to_axis_angle(ry @ rx)


def axis_angle_to_quaternion(aa: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle (radians) -> (..., 4) unit quaternions in **(w, x, y, z)** order.

    ``w = cos(theta / 2)``, ``(x, y, z) = sin(theta / 2) * axis``: the order of pxr's
    ``Gf.Quatf(real, imaginary)``. No sign is canonicalised, so angles above pi give ``w < 0``
    (the same rotation) and :func:`quaternion_to_axis_angle` returns the input unchanged for
    angles in [0, 2 pi).
    """
    aa = np.asarray(aa, dtype=np.float64)
    theta = np.linalg.norm(aa, axis=-1, keepdims=True)
    half = 0.5 * theta
    small = theta < 1e-4
    # sin(theta/2)/theta by its Taylor series near 0, where the quotient is 0/0.
    scale = np.where(small, 0.5 - theta**2 / 48.0, np.sin(half) / np.where(small, 1.0, theta))
    return np.concatenate([np.cos(half), aa * scale], axis=-1)


def quaternion_to_axis_angle(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions in (w, x, y, z) order (normalised here) -> (..., 3) axis-angle, radians.

    The angle is ``2 * atan2(|xyz|, w)`` in [0, 2 pi): the exact inverse of
    :func:`axis_angle_to_quaternion` on that range.
    """
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, v = q[..., :1], q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    theta = 2.0 * np.arctan2(s, w)
    small = s < 1e-8
    # Near the identity theta/s -> 2/w (w is close to +-1 there).
    # (NaN compares False, so a NaN w stays NaN instead of becoming the identity.)
    scale = np.where(small, 2.0 / np.where(np.abs(w) < 0.5, 1.0, w), theta / np.where(small, 1.0, s))
    return v * scale
