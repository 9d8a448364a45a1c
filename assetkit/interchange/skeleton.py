"""The SMPL-H joint hierarchy and an approximate rest skeleton for interchange files.

Joints 0..51 are SMPL-H's (22 body joints incl. the pelvis, then 15 per hand in MANO order,
left hand first), optionally followed by the two eyes (52, 53), exactly the order of
:mod:`assetkit.poses.layout`. Each finger's first joint hangs off its wrist (left 20, right
21), its other joints off the previous joint of the same finger; the eyes hang off the head.

:data:`REST_POSITIONS` is **approximate**: a rounded adult body in T-pose (arms horizontal,
palms down), in metres in SMPL's model frame (y up, x to the body's left, z forward, the origin
where SMPL's template has it, so the pelvis sits about 0.22 m below it). The true SMPL-H rest
joints depend on the licensed model and the body shape; a renderer should substitute its own
model's joint locations. Rotations and the root translation exported with this skeleton are
exact; only the bone lengths are illustrative.
"""

from __future__ import annotations

import numpy as np

from ..poses import layout as L

NUM_SMPLH_JOINTS = 52  # 22 body + 2 x 15 hand
LEFT_WRIST, RIGHT_WRIST, HEAD = 20, 21, 15

BODY_PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)


def _hand_parents(wrist: int, first: int) -> tuple[int, ...]:
    # MANO order: five fingers (index, middle, pinky, ring, thumb) of three joints each.
    out = []
    for finger in range(5):
        base = first + 3 * finger
        out += [wrist, base, base + 1]
    return tuple(out)


PARENTS = BODY_PARENTS + _hand_parents(LEFT_WRIST, 22) + _hand_parents(RIGHT_WRIST, 37) + (HEAD, HEAD)
"""Parent of each of the 54 joints of :data:`assetkit.poses.layout.JOINT_NAMES` (-1: root)."""

# World positions of the body joints (metres, T-pose), left side; the right side mirrors x.
_BODY_REST = np.array([
    (0.000, -0.220, 0.030), (0.070, -0.310, 0.020), (-0.070, -0.310, 0.020), (0.000, -0.100, 0.010),
    (0.100, -0.700, 0.030), (-0.100, -0.700, 0.030), (0.000, 0.030, 0.030), (0.090, -1.090, -0.010),
    (-0.090, -1.090, -0.010), (0.000, 0.090, 0.030), (0.120, -1.150, 0.110), (-0.120, -1.150, 0.110),
    (0.000, 0.300, -0.020), (0.080, 0.200, -0.010), (-0.080, 0.200, -0.010), (0.000, 0.390, 0.030),
    (0.170, 0.230, -0.020), (-0.170, 0.230, -0.020), (0.430, 0.210, -0.040), (-0.430, 0.210, -0.040),
    (0.680, 0.220, -0.040), (-0.680, 0.220, -0.040),
])  # fmt: skip

# Left hand, each joint relative to its parent (metres): index, middle, pinky, ring, thumb.
_LEFT_HAND_OFFSETS = np.array([
    (0.090, -0.005, 0.030), (0.035, 0.0, 0.0), (0.025, 0.0, 0.0),
    (0.095, -0.005, 0.010), (0.037, 0.0, 0.0), (0.027, 0.0, 0.0),
    (0.080, -0.010, -0.035), (0.022, 0.0, 0.0), (0.018, 0.0, 0.0),
    (0.090, -0.008, -0.012), (0.033, 0.0, 0.0), (0.025, 0.0, 0.0),
    (0.025, -0.015, 0.035), (0.025, -0.005, 0.020), (0.025, 0.0, 0.015),
])  # fmt: skip
_EYE_REST = np.array([(0.032, 0.460, 0.085), (-0.032, 0.460, 0.085)])


def _rest_positions() -> np.ndarray:
    pos = np.zeros((L.NUM_JOINTS, 3))
    pos[:22] = _BODY_REST
    mirror = np.array([-1.0, 1.0, 1.0])
    for first, _wrist, sign in ((22, LEFT_WRIST, np.ones(3)), (37, RIGHT_WRIST, mirror)):
        for k in range(15):
            j = first + k
            parent = PARENTS[j]
            pos[j] = pos[parent] + sign * _LEFT_HAND_OFFSETS[k]
    pos[52:] = _EYE_REST
    return np.round(pos, 6)  # drop float noise of the sums: the values are rounded anyway


REST_POSITIONS = _rest_positions()
"""(54, 3) approximate world joint positions in T-pose, metres (see the module docstring)."""


def joint_count(eyes: bool) -> int:
    """52 SMPL-H joints, or 54 with the two eye joints."""
    return L.NUM_JOINTS if eyes else NUM_SMPLH_JOINTS


def joint_paths(eyes: bool = False) -> list[str]:
    """UsdSkel joint paths (``pelvis/spine1/...``), parents before children, in layout order."""
    paths: list[str] = []
    for j in range(joint_count(eyes)):
        parent = PARENTS[j]
        paths.append(L.JOINT_NAMES[j] if parent < 0 else f"{paths[parent]}/{L.JOINT_NAMES[j]}")
    return paths


def rest_local_offsets(eyes: bool = False) -> np.ndarray:
    """(J, 3) each joint's rest translation relative to its parent (the root's: its world position), metres."""
    n = joint_count(eyes)
    parents = np.array(PARENTS[:n])
    pos = REST_POSITIONS[:n]
    return np.round(np.where((parents < 0)[:, None], pos, pos - pos[np.maximum(parents, 0)]), 6)
