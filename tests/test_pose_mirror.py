"""Mirroring: involution, joint permutation by names, forward-kinematics reflection."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from assetkit.poses import layout as L
from assetkit.poses.mirror import BODY_MIRROR, JOINT_MIRROR, mirror_hand, mirror_pose, mirror_rows, mirror_trans
from assetkit.poses.rotations import axis_angle_to_matrix, matrix_to_axis_angle

finite = st.floats(-3.0, 3.0, allow_nan=False, width=32)


@settings(max_examples=50, deadline=None)
@given(arrays(np.float32, st.tuples(st.integers(1, 5), st.just(162)), elements=finite))
def test_mirror_twice_is_identity(pose):
    assert np.array_equal(mirror_pose(mirror_pose(pose)), pose)


@settings(max_examples=30, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 4), st.just(3)), elements=finite))
def test_mirror_trans_twice_is_identity(trans):
    assert np.array_equal(mirror_trans(mirror_trans(trans)), trans)


def _swap_name(name: str) -> str:
    if name.startswith("left_"):
        return "right_" + name[5:]
    if name.startswith("right_"):
        return "left_" + name[6:]
    return name


def test_permutation_matches_joint_names():
    names = L.JOINT_NAMES
    for i, src in enumerate(JOINT_MIRROR):
        assert names[src] == _swap_name(names[i]), (names[i], names[src])
    # The body permutation is the one the issue states.
    assert BODY_MIRROR.tolist() == [0, 2, 1, 3, 5, 4, 6, 8, 7, 9, 11, 10, 12, 14, 13, 15, 17, 16, 19, 18, 21, 20]


def test_mirror_negates_y_and_z_of_every_joint_including_root():
    pose = np.zeros((1, 162))
    pose[0, 0:3] = [0.1, 0.2, 0.3]  # root
    pose[0, 3:6] = [0.4, 0.5, 0.6]  # left hip -> lands on right hip (joint 2)
    out = mirror_pose(pose)
    assert np.allclose(out[0, 0:3], [0.1, -0.2, -0.3])
    assert np.allclose(out[0, 6:9], [0.4, -0.5, -0.6])
    assert np.allclose(out[0, 3:6], 0.0)


def test_hands_and_eyes_swap():
    pose = np.zeros((1, 162))
    pose[0, L.LEFT_HAND] = np.tile([0.1, 0.2, 0.3], 15)
    pose[0, L.LEFT_EYE] = [0.05, 0.06, 0.07]
    out = mirror_pose(pose)
    assert np.allclose(out[0, L.RIGHT_HAND], np.tile([0.1, -0.2, -0.3], 15))
    assert np.allclose(out[0, L.LEFT_HAND], 0.0)
    assert np.allclose(out[0, L.RIGHT_EYE], [0.05, -0.06, -0.07])
    assert np.allclose(mirror_hand(pose[0, L.LEFT_HAND]), out[0, L.RIGHT_HAND])


def test_axis_angle_mirror_is_reflection_conjugate():
    rng = np.random.default_rng(0)
    aa = rng.normal(0, 1, (100, 3))
    s = np.diag([-1.0, 1.0, 1.0])
    expected = s @ axis_angle_to_matrix(aa) @ s
    mirrored = aa * [1, -1, -1]
    assert np.allclose(axis_angle_to_matrix(mirrored), expected, atol=1e-12)
    assert np.allclose(
        axis_angle_to_matrix(matrix_to_axis_angle(axis_angle_to_matrix(aa))), axis_angle_to_matrix(aa), atol=1e-9
    )


# A symmetric SMPL-like skeleton: parents of joints 0..21 and rest offsets (metres) from the
# parent, left joints at +x, right joints their mirror.
PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19]
_LEFT_OFFSETS = {
    1: [0.06, -0.09, 0.0],
    4: [0.04, -0.38, 0.0],
    7: [-0.01, -0.40, -0.04],
    10: [0.02, -0.06, 0.12],
    13: [0.07, 0.11, -0.02],
    16: [0.12, 0.04, -0.01],
    18: [0.26, -0.01, -0.02],
    20: [0.25, 0.01, 0.0],
}


def _offsets() -> np.ndarray:
    off = np.zeros((22, 3))
    off[3], off[6], off[9], off[12], off[15] = (
        [0, 0.1, -0.02],
        [0, 0.14, 0.0],
        [0, 0.05, 0.02],
        [0, 0.21, -0.03],
        [0, 0.09, 0.05],
    )
    for j, v in _LEFT_OFFSETS.items():
        off[j] = v
        off[BODY_MIRROR[j]] = [-v[0], v[1], v[2]]
    return off


def _fk(pose: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """World joint positions (22,3) of a 162-wide pose row with root translation ``trans``."""
    rots = axis_angle_to_matrix(pose[:66].reshape(22, 3))
    off = _offsets()
    glob = np.zeros((22, 3, 3))
    pos = np.zeros((22, 3))
    for j in range(22):
        p = PARENTS[j]
        if p < 0:
            glob[j] = rots[j]
            pos[j] = trans
        else:
            glob[j] = glob[p] @ rots[j]
            pos[j] = pos[p] + glob[p] @ off[j]
    return pos


def test_skeleton_is_symmetric():
    off = _offsets()
    assert np.allclose(off[BODY_MIRROR] * [-1, 1, 1], off)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_fk_of_mirrored_pose_is_reflection_of_fk(seed):
    rng = np.random.default_rng(seed)
    pose = rng.normal(0, 0.6, (1, 162))
    trans = rng.normal(0, 1, (1, 3))
    jaw = np.zeros((1, 3))
    mpose, _, mtrans = mirror_rows(pose, jaw, trans, np.array([True]))
    original = _fk(pose[0], trans[0])
    mirrored = _fk(mpose[0], mtrans[0])
    # Joint j of the mirror sits where the reflection of its twin was.
    assert np.allclose(mirrored, (original * [-1, 1, 1])[BODY_MIRROR], atol=1e-9)


def test_mirror_rows_only_touches_masked_rows():
    rng = np.random.default_rng(1)
    pose = rng.normal(size=(4, 162))
    jaw = rng.normal(size=(4, 3))
    trans = rng.normal(size=(4, 3))
    mask = np.array([True, False, True, False])
    p2, j2, t2 = mirror_rows(pose, jaw, trans, mask)
    assert np.array_equal(p2[~mask], pose[~mask]) and np.array_equal(t2[~mask], trans[~mask])
    assert np.array_equal(p2[mask], mirror_pose(pose[mask]))
    assert np.array_equal(j2[mask], jaw[mask] * [1, -1, -1])
    assert np.array_equal(t2[mask][:, 0], -trans[mask][:, 0])


def test_mirror_rows_in_place_overwrites_inputs_with_the_copying_result():
    rng = np.random.default_rng(2)
    pose = rng.normal(size=(5, 162)).astype(np.float32)
    jaw = rng.normal(size=(5, 3)).astype(np.float32)
    trans = rng.normal(size=(5, 3)).astype(np.float32)
    mask = np.array([True, False, False, True, True])
    expect = mirror_rows(pose, jaw, trans, mask)
    got = mirror_rows(pose, jaw, trans, mask, in_place=True)
    assert all(g is a for g, a in zip(got, (pose, jaw, trans), strict=True))  # the inputs, overwritten
    for g, e in zip(got, expect, strict=True):
        assert np.array_equal(g, e) and g.dtype == e.dtype
