"""Mirroring poses across the sagittal plane (the body's x = 0 plane in SMPL's frame).

A reflection ``diag(-1, 1, 1)`` maps a rotation ``R`` to ``S R S``; for an axis-angle vector
``(x, y, z)`` that is ``(x, -y, -z)``. Mirroring a pose therefore swaps each left joint with
its right twin and negates the y and z components of every joint, the root included; the two
hands and the two eyes swap the same way, and translation x is negated. (The exact mirror of
translation also depends on the subject's pelvis offset from the origin of the body model,
which is not zero: negating x mirrors about the pelvis, not about the model's origin.)
"""

from __future__ import annotations

import numpy as np

from . import layout as L

# SMPL-H body joints 0..21 after mirroring: joint i takes the values of BODY_MIRROR[i].
BODY_MIRROR = np.array([0, 2, 1, 3, 5, 4, 6, 8, 7, 9, 11, 10, 12, 14, 13, 15, 17, 16, 19, 18, 21, 20])


def _joint_permutation() -> np.ndarray:
    hand = np.arange(15)
    perm = np.concatenate([BODY_MIRROR, 37 + hand, 22 + hand, [53, 52]])  # hands and eyes swap sides
    return perm


JOINT_MIRROR = _joint_permutation()  # (54,) over the whole layout
_SIGN = np.array([1.0, -1.0, -1.0])
# The same as one column permutation and sign per value of a 162-wide row (one gather).
_COLUMNS = (3 * JOINT_MIRROR[:, None] + np.arange(3)).reshape(-1)
_COLUMN_SIGN = np.tile(_SIGN, L.NUM_JOINTS)


def mirror_axis_angle(aa: np.ndarray) -> np.ndarray:
    """Reflect rotations ``(..., 3)`` axis-angle: ``(x, y, z) -> (x, -y, -z)``."""
    return np.asarray(aa) * _SIGN.astype(np.asarray(aa).dtype)


def mirror_pose(pose: np.ndarray) -> np.ndarray:
    """Mirror 162-wide layout rows ``(n, 162)``: permute joints (left<->right, hands, eyes), negate y, z."""
    return _mirrored(np.asarray(pose))


def _mirrored(pose: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """The mirror of ``pose``'s rows (all of them, or the indices ``rows`` (m,) of a 2-D
    ``pose``) as a new array: one gather of the permuted columns, the signs applied in place."""
    out = pose[..., _COLUMNS] if rows is None else pose[rows[:, None], _COLUMNS]
    out *= _COLUMN_SIGN.astype(pose.dtype)
    return out


def mirror_hand(hand: np.ndarray) -> np.ndarray:
    """A left hand pose (..., 45) as the equivalent right hand pose, or vice versa."""
    hand = np.asarray(hand)
    return mirror_axis_angle(hand.reshape(hand.shape[:-1] + (15, 3))).reshape(hand.shape)


def mirror_trans(trans: np.ndarray) -> np.ndarray:
    """Negate translation x (n, 3), metres."""
    out = np.array(trans, copy=True)
    out[..., 0] *= -1
    return out


def mirror_rows(
    pose: np.ndarray, jaw: np.ndarray, trans: np.ndarray, mask: np.ndarray, *, in_place: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mirror the rows where ``mask`` (n,) is true; pose (n,162), jaw (n,3), trans (n,3).

    Returns new arrays unless ``in_place``, which overwrites the inputs' masked rows instead
    (samplers that own freshly gathered arrays save three full copies per chunk)."""
    if not in_place:
        pose, jaw, trans = pose.copy(), jaw.copy(), trans.copy()
    if mask.any():
        rows = np.flatnonzero(mask)
        pose[rows] = _mirrored(pose, rows)  # mirror_pose(pose[mask]) with one copy instead of two
        jaw[rows] = mirror_axis_angle(jaw[rows])
        trans[rows, 0] *= -1
    return pose, jaw, trans
