"""Readers on fixtures built here in the real key layouts: AMASS SMPL+H / SMPL-X / partial
SMPL-X npz, MoSh pickles (new, and Python 2 style at protocols 0 and 2), subject shape files,
MANO hand libraries, expression npz and Live Link Face CSV."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

from assetkit.errors import MissingKey, UnsupportedFormat
from assetkit.poses import layout as L
from assetkit.poses.readers import read_source
from assetkit.poses.records import ExpressionLibrary, HandLibrary, Motion, SubjectShape
from tests.conftest import smplh_npz, smplx_npz
from tests.pose_fixtures import livelink_csv, mosh_legacy, mosh_stageii, npy_bytes, npz_bytes, py2_pickle


def read(name: str, data: bytes, **kw):
    return read_source(Path("/virtual") / name, data, **kw)


# --- AMASS SMPL+H --------------------------------------------------------------------------
@pytest.mark.parametrize(
    "gender, expected", [(np.array("male"), "male"), (np.array(b"female"), "female"), (np.array("Neutral "), "neutral")]
)
def test_smplh_reads_str_and_bytes_gender(gender, expected):
    src = smplh_npz(frames=12, fps=120.0, gender=None)
    src["gender"] = gender
    m = read("S1/walk_poses.npz", npz_bytes(src))
    assert isinstance(m, Motion)
    assert (m.kind, m.surface_model, m.fps, m.fps_source, m.gender) == ("amass-smplh", "smplh", 120.0, "file", expected)
    assert m.pose.shape == (12, 162) and m.pose.dtype == np.float64
    np.testing.assert_array_equal(m.pose[:, :156], src["poses"])  # SMPL+H order is the layout's first 156
    assert not m.pose[:, L.EYES].any() and not m.jaw.any()
    np.testing.assert_array_equal(m.trans, src["trans"])
    np.testing.assert_array_equal(m.betas, src["betas"])


def test_smplh_hands_land_on_the_hand_joints():
    src = smplh_npz(frames=3)
    src["poses"] = np.zeros((3, 156))
    src["poses"][:, 66] = 1.0  # first left-hand value (left_index1 x)
    src["poses"][:, 155] = 2.0  # last right-hand value (right_thumb3 z)
    m = read("a_poses.npz", npz_bytes(src))
    assert m.pose[0, L.LEFT_HAND][0] == 1.0 and m.pose[0, L.RIGHT_HAND][-1] == 2.0
    assert L.JOINT_NAMES[66 // 3] == "left_index1" and L.JOINT_NAMES[155 // 3] == "right_thumb3"


def test_smplh_ignores_dmpls_and_marker_keys_even_object_arrays():
    src = smplh_npz(frames=5)
    src["marker_data"] = np.zeros((5, 40, 3))
    src["marker_labels"] = np.array([{"not": "data"}], dtype=object)  # would need pickle; never loaded
    m = read("x_poses.npz", npz_bytes(src))
    assert m.frames == 5


def test_smplh_per_frame_betas_use_first_row():
    src = smplh_npz(frames=4)
    src["betas"] = np.tile(np.arange(16.0), (4, 1))
    assert read("b_poses.npz", npz_bytes(src)).betas.tolist() == list(range(16))


def test_kind_is_recognised_by_content_not_name():
    m = read("renamed.dat", npz_bytes(smplh_npz(frames=4)))
    assert isinstance(m, Motion) and m.kind == "amass-smplh"


# --- AMASS SMPL-X --------------------------------------------------------------------------
def _check_smplx_mapping(m: Motion, poses: np.ndarray):
    np.testing.assert_array_equal(m.pose[:, L.ROOT], poses[:, 0:3])
    np.testing.assert_array_equal(m.pose[:, L.BODY], poses[:, 3:66])
    np.testing.assert_array_equal(m.jaw, poses[:, 66:69])
    np.testing.assert_array_equal(m.pose[:, L.LEFT_EYE], poses[:, 69:72])
    np.testing.assert_array_equal(m.pose[:, L.RIGHT_EYE], poses[:, 72:75])
    np.testing.assert_array_equal(m.pose[:, L.LEFT_HAND], poses[:, 75:120])
    np.testing.assert_array_equal(m.pose[:, L.RIGHT_HAND], poses[:, 120:165])


@pytest.mark.parametrize("split", [True, False], ids=["split-keys", "plain-165"])
def test_smplx_stageii(split):
    src = smplx_npz(frames=9, fps=120.0, split=split)
    m = read("S2/take_stageii.npz", npz_bytes(src))
    assert (m.kind, m.surface_model, m.fps, m.gender) == ("amass-smplx", "smplx", 120.0, "female")
    _check_smplx_mapping(m, src["poses"])


def test_smplx_split_keys_without_poses_and_bytes_gender():
    src = smplx_npz(frames=6, poses=None, gender=b"male")
    m = read("t_stageii.npz", npz_bytes(src))
    full = np.concatenate([src[k] for k in ("root_orient", "pose_body", "pose_jaw", "pose_eye", "pose_hand")], 1)
    _check_smplx_mapping(m, full)
    assert m.gender == "male"


def test_smplx_surface_model_smplh_is_recorded():
    m = read("u_stageii.npz", npz_bytes(smplx_npz(frames=4, surface_model_type=np.array("smplh"))))
    assert m.surface_model == "smplh"


def _partial(frames=10):
    rng = np.random.default_rng(7)
    return {
        "root_orient": rng.normal(size=(frames, 3)),
        "pose_body": rng.normal(size=(frames, 63)),
        "pose_hand": rng.normal(size=(frames, 90)),
        "trans": rng.normal(size=(frames, 3)),
    }


def test_partial_smplx_needs_source_fps():
    with pytest.raises(MissingKey) as exc:
        read("tool_output.npz", npz_bytes(_partial()))
    msg = str(exc.value)
    assert "tool_output.npz" in msg and "mocap_frame_rate" in msg and "--source-fps" in msg


def test_partial_smplx_with_source_fps():
    src = _partial()
    m = read("tool_output.npz", npz_bytes(src), source_fps=50.0)
    assert (m.kind, m.fps, m.fps_source, m.gender) == ("smplx-partial", 50.0, "flag", None)
    np.testing.assert_array_equal(m.pose[:, 66:156], src["pose_hand"])
    assert not m.jaw.any() and not m.pose[:, L.EYES].any() and m.betas.size == 0


def test_file_rate_wins_over_source_fps_flag():
    m = read("v_stageii.npz", npz_bytes(smplx_npz(frames=4, fps=60.0)), source_fps=25.0)
    assert (m.fps, m.fps_source) == (60.0, "file")


# --- MoSh pickles ----------------------------------------------------------------------------
@pytest.mark.parametrize("protocol", [0, 2])
def test_mosh_legacy_python2_pickle(protocol):
    src = mosh_legacy(frames=20, fps=120.0)
    data = py2_pickle(src, protocol)
    assert b"numpy.core.multiarray" in data and b"_codecs" not in data  # really py2-shaped
    m = read("old_mosh.pkl", data)
    assert (m.kind, m.surface_model, m.fps, m.gender) == ("mosh-legacy", "smplh", 120.0, "male")
    np.testing.assert_array_equal(m.pose[:, :156], src["pose_est_fullposes"])
    np.testing.assert_array_equal(m.trans, src["pose_est_trans"])
    np.testing.assert_array_equal(m.betas, src["shape_est_betas"])


@pytest.mark.parametrize("protocol", [2, pickle.DEFAULT_PROTOCOL, pickle.HIGHEST_PROTOCOL])
def test_mosh_stageii_pickle(protocol):
    src = mosh_stageii(frames=24, fps=60.0)
    m = read("new_mosh_stageii.pkl", pickle.dumps(src, protocol=protocol))
    assert (m.kind, m.surface_model, m.fps, m.gender) == ("mosh-stageii", "smplx", 60.0, "female")
    _check_smplx_mapping(m, src["fullpose"])


def test_mosh_stageii_smplh_width_and_top_level_rate():
    src = mosh_stageii(width=156)
    del src["stageii_debug_details"]
    src["mocap_frame_rate"] = 30.0
    m = read("p.pkl", pickle.dumps(src))
    assert (m.surface_model, m.fps) == ("smplh", 30.0)
    np.testing.assert_array_equal(m.pose[:, :156], src["fullpose"])


def test_pickle_without_mosh_keys_is_unsupported():
    with pytest.raises(UnsupportedFormat, match="not a MoSh stage-II result"):
        read("other.pkl", pickle.dumps({"a": np.zeros(3)}))
    with pytest.raises(UnsupportedFormat, match="holds a list"):
        read("list.pkl", pickle.dumps([1, 2]))


# --- shape files ---------------------------------------------------------------------------
def test_shape_npz_and_stagei_are_subject_shapes():
    s = read("S1/shape.npz", npz_bytes({"gender": np.array(b"female"), "betas": np.arange(16.0)}))
    assert isinstance(s, SubjectShape) and (s.kind, s.gender) == ("smplh-shape", "female")
    assert s.betas.tolist() == list(range(16))
    st = read("S1/S1_stagei.npz", npz_bytes({"betas": np.ones(10), "marker_latent": np.zeros((4, 3))}))
    assert isinstance(st, SubjectShape) and (st.kind, st.gender) == ("smplx-stagei", None)


def test_npz_without_pose_data_is_unsupported():
    with pytest.raises(UnsupportedFormat, match="keys: betas"):
        read("random.npz", npz_bytes({"betas": np.ones(10)}))


# --- MANO hand libraries -------------------------------------------------------------------
@pytest.mark.parametrize("side", ["L", "R"])
def test_mano_hand_library(side):
    poses = np.random.default_rng(1).normal(0, 0.3, (7, 45))
    h = read(f"handsOnly_REGISTRATIONS_r_lm___POSES___{side}.npy", npy_bytes(poses))
    assert isinstance(h, HandLibrary) and h.side == side and h.kind == "mano-hands"
    np.testing.assert_array_equal(h.poses, poses)


def test_hand_library_needs_side_in_name():
    with pytest.raises(UnsupportedFormat, match="does not say the side"):
        read("hands.npy", npy_bytes(np.zeros((3, 45))))
    with pytest.raises(UnsupportedFormat, match=r"not a MANO hand pose library \(N,45\)"):
        read("x___L.npy", npy_bytes(np.zeros((3, 44))))


# --- expressions -----------------------------------------------------------------------------
def test_expression_npz():
    rng = np.random.default_rng(2)
    names = np.array(["JawOpen", "EyeBlinkLeft", "MouthSmileLeft"])
    src = {
        "weights": rng.random((8, 3)),
        "names": names,
        "eye_pose": rng.normal(size=(8, 6)),
        "jaw": rng.normal(size=(8, 3)),
    }
    e = read("expr.npz", npz_bytes(src))
    assert isinstance(e, ExpressionLibrary) and e.names == names.tolist() and e.kind == "expressions"
    np.testing.assert_array_equal(e.weights, src["weights"])
    np.testing.assert_array_equal(e.eye_pose, src["eye_pose"])
    np.testing.assert_array_equal(e.jaw, src["jaw"])
    e2 = read("expr2.npz", npz_bytes({"weights": src["weights"], "names": np.array([b"a", b"b", b"c"])}))
    assert e2.names == ["a", "b", "c"] and e2.eye_pose is None and e2.jaw is None


@pytest.mark.parametrize(
    "yaw, pitch, expected",
    [
        (0.3, 0.0, (0.0, 0.3, 0.0)),  # R_y(yaw): axis y
        (0.0, -0.2, (-0.2, 0.0, 0.0)),  # R_x(pitch): axis x
        (0.0, 0.0, (0.0, 0.0, 0.0)),
    ],
)
def test_livelink_csv(yaw, pitch, expected):
    e = read("take.csv", livelink_csv(frames=5, yaw=yaw, pitch=pitch).encode())
    assert isinstance(e, ExpressionLibrary) and e.kind == "arkit-csv"
    assert e.weights.shape == (5, 52) and e.names[17] == "JawOpen"
    np.testing.assert_allclose(e.weights[:, 17], [0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(e.eye_pose[:, 0:3], np.tile(expected, (5, 1)), atol=1e-12)
    np.testing.assert_allclose(e.eye_pose[:, 3:6], np.tile(expected, (5, 1)), atol=1e-12)


def test_livelink_csv_yaw_and_pitch_compose_as_ry_times_rx():
    from assetkit.poses.rotations import axis_angle_to_matrix

    e = read("take.csv", livelink_csv(frames=1, yaw=0.5, pitch=0.4).encode())
    cy, sy, cp, sp = np.cos(0.5), np.sin(0.5), np.cos(0.4), np.sin(0.4)
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    np.testing.assert_allclose(axis_angle_to_matrix(e.eye_pose[0, :3]), ry @ rx, atol=1e-12)


def test_csv_that_is_not_livelink_is_unsupported():
    with pytest.raises(UnsupportedFormat, match="not a Live Link Face export"):
        read("table.csv", b"a,b\n1,2\n")


# --- npz member decoding ---------------------------------------------------------------------
@pytest.mark.parametrize("variant", ["compressed", "fortran", "big-endian", "float32", "v2-header"])
def test_npz_member_variants_read_the_same_values(variant):
    import io as _io

    src = smplh_npz(frames=9)
    d = dict(src)
    if variant == "fortran":
        d["poses"] = np.asfortranarray(src["poses"])
    elif variant == "big-endian":
        d["poses"] = src["poses"].astype(">f8")
    elif variant == "float32":
        d["poses"] = src["poses"].astype(np.float32)
    buf = _io.BytesIO()
    if variant == "compressed":
        np.savez_compressed(buf, **d)
    elif variant == "v2-header":
        import zipfile

        with zipfile.ZipFile(buf, "w") as zf:
            for k, v in d.items():
                with zf.open(f"{k}.npy", "w") as fh:
                    np.lib.format.write_array(fh, np.asanyarray(v), version=(2, 0))
    else:
        np.savez(buf, **d)
    m = read("v_poses.npz", buf.getvalue())
    np.testing.assert_array_equal(m.pose[:, :156], d["poses"].astype(np.float64))
    np.testing.assert_array_equal(m.trans, src["trans"])
    assert m.gender == "male" and m.fps == 60.0


def test_npz_member_with_wrong_data_length_is_unreadable():
    import zipfile

    from assetkit.errors import UnreadableFile

    buf = __import__("io").BytesIO()
    src = smplh_npz(frames=4)
    with zipfile.ZipFile(buf, "w") as zf:
        for k, v in src.items():
            raw = npy_bytes(v)
            zf.writestr(f"{k}.npy", raw[:-8] if k == "poses" else raw)  # CRC is right, length is not
    with pytest.raises(UnreadableFile, match="'poses' holds .* data bytes"):
        read("w_poses.npz", buf.getvalue())


def test_partial_smplx_with_only_poses_165_and_trans():
    src = smplx_npz(frames=10, split=False)
    partial = {"poses": src["poses"], "trans": src["trans"]}
    with pytest.raises(MissingKey, match="--source-fps"):
        read("tool.npz", npz_bytes(partial))
    m = read("tool.npz", npz_bytes(partial), source_fps=60.0)
    assert (m.kind, m.surface_model, m.fps, m.gender) == ("smplx-partial", "smplx", 60.0, None)
    _check_smplx_mapping(m, src["poses"])


def test_poses_165_with_smplh_keys_is_a_mismatch():
    from assetkit.errors import BadShape

    src = smplh_npz(frames=5)
    src["poses"] = np.zeros((5, 165))
    with pytest.raises(BadShape, match="width 165 .SMPL-X. in a file with SMPL.H keys"):
        read("mix_poses.npz", npz_bytes(src))


def test_huge_finite_values_are_not_mistaken_for_inf():
    from assetkit.poses.readers import _check_finite

    _check_finite(np.full((4, 3), 1e308), "trans", "x")  # the sum overflows; every value is finite
    src = smplh_npz(frames=4)
    src["trans"] = np.full((4, 3), 1e308)
    from assetkit.errors import NonFiniteValues as NF

    # finite in float64 but Inf in the float32 store: refused after the conversion
    with pytest.raises(NF, match="trans holds NaN, Inf or values beyond float32 range in 4 row.s., first at row 0"):
        read("big_poses.npz", npz_bytes(src))
    src["trans"][2, 1] = -np.inf
    from assetkit.errors import NonFiniteValues

    with pytest.raises(NonFiniteValues, match="trans holds NaN or Inf in 1 row.s., first at row 2"):
        read("big_poses.npz", npz_bytes(src))


def test_npz_member_whose_local_header_is_not_there_is_unreadable():
    """The central directory points at a member's local header; where those bytes are not one
    (overwritten, or an offset past the end), the member is named, not read from wrong bytes."""
    import io
    import zipfile

    from assetkit.errors import UnreadableFile

    data = bytearray(npz_bytes(smplh_npz(frames=4)))
    off = zipfile.ZipFile(io.BytesIO(bytes(data))).getinfo("trans.npy").header_offset
    assert off > 0  # not the first member, whose signature is the file's magic
    data[off : off + 4] = b"XXXX"
    with pytest.raises(UnreadableFile, match="'trans' is truncated or corrupt \\(bad local header\\)"):
        read("h_poses.npz", bytes(data))
