"""Forward kinematics for pose previews: hand-computed joint positions, invariants, body models."""

from __future__ import annotations

import io

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from assetkit.errors import BadShape, UnreadableFile
from assetkit.interchange import skeleton as S
from assetkit.poses.mirror import JOINT_MIRROR, mirror_pose, mirror_trans
from assetkit.preview.fk import (
    APPROXIMATE,
    approximate_skeleton,
    forward_kinematics,
    model_skeleton,
    skeleton_for,
)

SKEL = approximate_skeleton()
J = {name: i for i, name in enumerate(S.L.JOINT_NAMES)}
REFLECT = np.array([-1.0, 1.0, 1.0])


def zero_pose() -> np.ndarray:
    return np.zeros((54, 3))


def test_zero_pose_is_the_rest_skeleton():
    np.testing.assert_allclose(forward_kinematics(zero_pose(), SKEL), S.REST_POSITIONS, atol=1e-12)


def test_a_52_joint_pose_gets_rest_eyes():
    out = forward_kinematics(np.zeros((52, 3)), SKEL)
    np.testing.assert_allclose(out[52:], S.REST_POSITIONS[52:], atol=1e-12)


def test_elbow_quarter_turn_about_y_by_hand():
    # Left elbow at (0.43, 0.21, -0.04), wrist at (0.68, 0.22, -0.04): the forearm (0.25, 0.01, 0)
    # turned +90 deg about y becomes (0, 0.01, -0.25), so the wrist moves to (0.43, 0.22, -0.29).
    p = zero_pose()
    p[J["left_elbow"]] = [0.0, np.pi / 2, 0.0]
    out = forward_kinematics(p, SKEL)
    np.testing.assert_allclose(out[J["left_wrist"]], [0.43, 0.22, -0.29], atol=1e-9)
    np.testing.assert_allclose(out[: J["left_elbow"] + 1], S.REST_POSITIONS[: J["left_elbow"] + 1], atol=1e-12)
    # The fingers ride along: each keeps its offset from the wrist, turned the same way.
    rot = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    off = S.REST_POSITIONS[22:37] - S.REST_POSITIONS[J["left_wrist"]]
    np.testing.assert_allclose(out[22:37] - out[J["left_wrist"]], off @ rot.T, atol=1e-9)


def test_arms_down_from_the_tpose():
    # Shoulder -pi/2 about z turns the left arm from +x to -y: the elbow hangs 0.26 m below the shoulder.
    p = zero_pose()
    p[J["left_shoulder"]] = [0.0, 0.0, -np.pi / 2]
    out = forward_kinematics(p, SKEL)
    sh = S.REST_POSITIONS[J["left_shoulder"]]
    np.testing.assert_allclose(out[J["left_elbow"]], sh + [-0.02, -0.26, -0.02], atol=1e-9)


def test_root_rotation_and_translation():
    # Root pi about y: every joint turns about the pelvis (x and z relative to it negate), then trans adds.
    p = zero_pose()
    p[0] = [0.0, np.pi, 0.0]
    t = np.array([0.5, 1.0, -2.0])
    out = forward_kinematics(p, SKEL, trans=t)
    pelvis = S.REST_POSITIONS[0]
    rel = S.REST_POSITIONS - pelvis
    np.testing.assert_allclose(out, pelvis + rel * [-1.0, 1.0, -1.0] + t, atol=1e-9)
    np.testing.assert_allclose(forward_kinematics(p, SKEL, root=False), S.REST_POSITIONS, atol=1e-12)


def test_batched_equals_one_by_one():
    rng = np.random.default_rng(3)
    poses = rng.normal(0, 0.6, (2, 3, 54, 3))
    trans = rng.normal(0, 1, (2, 3, 3))
    out = forward_kinematics(poses, SKEL, trans=trans)
    assert out.shape == (2, 3, 54, 3)
    for a in range(2):
        for b in range(3):
            np.testing.assert_allclose(out[a, b], forward_kinematics(poses[a, b], SKEL, trans=trans[a, b]))


def test_bad_pose_shape():
    with pytest.raises(BadShape, match="52 or 54"):
        forward_kinematics(np.zeros((22, 3)), SKEL)


POSES = arrays(np.float64, (54, 3), elements=st.floats(-2.5, 2.5, allow_nan=False))
TRANS = arrays(np.float64, (3,), elements=st.floats(-3, 3, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(POSES, TRANS)
def test_bone_lengths_are_kept(pose, trans):
    out = forward_kinematics(pose, SKEL, trans=trans)
    parents = SKEL.parents[1:]
    rest = np.linalg.norm(S.REST_POSITIONS[1:] - S.REST_POSITIONS[parents], axis=1)
    np.testing.assert_allclose(np.linalg.norm(out[1:] - out[parents], axis=1), rest, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(POSES, TRANS)
def test_mirrored_pose_gives_the_mirror_image(pose, trans):
    # The approximate skeleton is left/right symmetric, so mirroring the pose (swap sides, negate
    # axis-angle y and z, negate translation x) must reflect every joint across x = 0, sides swapped.
    out = forward_kinematics(pose, SKEL, trans=trans)
    mirrored = forward_kinematics(mirror_pose(pose.reshape(1, 162)).reshape(54, 3), SKEL, trans=mirror_trans(trans))
    np.testing.assert_allclose(mirrored[JOINT_MIRROR], out * REFLECT, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(POSES)
def test_mirror_twice_is_identity_through_fk(pose):
    twice = mirror_pose(mirror_pose(pose.reshape(1, 162))).reshape(54, 3)
    np.testing.assert_allclose(forward_kinematics(twice, SKEL), forward_kinematics(pose, SKEL), atol=1e-12)


# --- rest joints from a body model -------------------------------------------------------------


def smplh_model_npz(joints: np.ndarray, parents=S.PARENTS[:52], regressor_rows: int = 52, **drop) -> bytes:
    """An SMPL-H-layout model.npz whose vertices are the joints themselves (two per joint) and
    whose J_regressor averages each pair, so the regressed joints are ``joints`` (52, 3)."""
    v = np.repeat(joints, 2, axis=0) + np.tile([[0.0, 0.01, 0.0], [0.0, -0.01, 0.0]], (52, 1))
    reg = np.zeros((regressor_rows, v.shape[0]))
    for j in range(min(52, regressor_rows)):
        reg[j, 2 * j : 2 * j + 2] = 0.5
    shapedirs = np.zeros((v.shape[0], 3, 10))
    shapedirs[:, 1, 0] = 0.1  # beta 0 raises every vertex 10 cm
    kintree = np.stack([np.array(parents, dtype=np.int64), np.arange(52)])
    kintree[0, 0] = np.iinfo(np.uint32).max
    members = {
        "v_template": v,
        "shapedirs": shapedirs,
        "J_regressor": reg,
        "kintree_table": kintree,
        "f": np.zeros((1, 3), np.uint32),
    }
    for k in drop:
        members.pop(k)
    buf = io.BytesIO()
    np.savez(buf, **members)
    return buf.getvalue()


def test_model_skeleton_regresses_the_joints(tmp_path):
    joints = S.REST_POSITIONS[:52] * 1.1  # a taller body than the approximate one
    path = tmp_path / "model.npz"
    path.write_bytes(smplh_model_npz(joints))
    skel = model_skeleton(path)
    assert skel.source == str(path)
    np.testing.assert_allclose(skel.rest[:52], joints, atol=1e-12)
    # The eyes keep their approximate offset from the head.
    np.testing.assert_allclose(skel.rest[52:] - skel.rest[15], S.REST_POSITIONS[52:] - S.REST_POSITIONS[15])
    shaped = model_skeleton(path, betas=np.array([2.0, 0, 0]))
    np.testing.assert_allclose(shaped.rest[:52], joints + [0.0, 0.2, 0.0], atol=1e-12)
    # Posing uses them: the zero pose is the model's rest skeleton.
    np.testing.assert_allclose(forward_kinematics(zero_pose(), skel), skel.rest, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"parents": tuple(range(-1, 51))}, "kinematic tree"),
        ({"regressor_rows": 24}, "J_regressor has shape"),
        ({"J_regressor": True}, "no 'J_regressor'"),
        ({"kintree_table": True}, "kinematic tree"),
    ],
)
def test_model_that_is_not_smplh_is_refused_and_skeleton_for_falls_back(tmp_path, kwargs, message):
    path = tmp_path / "model.npz"
    path.write_bytes(smplh_model_npz(S.REST_POSITIONS[:52], **kwargs))
    with pytest.raises(BadShape, match=message):
        model_skeleton(path)
    with pytest.raises(BadShape):  # asked for by name: the error stands
        skeleton_for(None, path)


def test_library_model_used_when_smplh_else_approximate_with_a_note(tmp_path):
    from assetkit.identity.fits import EMBEDDED
    from assetkit.library import Library

    lib = Library(tmp_path / "lib")
    assert skeleton_for(lib).source == APPROXIMATE and skeleton_for(lib).note == ""
    folder = lib.root / EMBEDDED
    folder.mkdir(parents=True)
    (folder / "smplh_neutral.npz").write_bytes(smplh_model_npz(S.REST_POSITIONS[:52], parents=tuple(range(-1, 51))))
    skel = skeleton_for(lib)
    assert skel.source == APPROXIMATE and "kinematic tree" in skel.note
    (folder / "smplh_neutral.npz").write_bytes(smplh_model_npz(S.REST_POSITIONS[:52] * 0.9))
    assert skeleton_for(lib).source.endswith("smplh_neutral.npz")


def test_model_file_that_is_not_an_npz(tmp_path):
    path = tmp_path / "model.npz"
    path.write_bytes(b"not a zip")
    with pytest.raises(UnreadableFile, match="does not read as an npz"):
        model_skeleton(path)
