"""Values and budgets at ingest: arrays finite after conversion to the stored float32,
plausibility bounds (axis-angle magnitudes, translations, betas, blendshape weights, frame
rates 1-1000 fps), and claims (npy headers, npz members, pickled arrays, resampled frames)
compared with what the file can hold before anything is allocated. Each bad file is
rejected with its reason while a good file of the same run is ingested."""

from __future__ import annotations

import io
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest

from assetkit.budgets import check_bound, check_stored_finite
from assetkit.errors import BadShape, NonFiniteValues
from assetkit.ingest import IngestOptions, ingest
from assetkit.library import Library
from tests.conftest import make_tree, smplh_npz
from tests.pose_fixtures import npy_bytes, npz_bytes


@pytest.fixture
def lib(tmp_path) -> Library:
    return Library(tmp_path / "lib")


def run_one(lib, tmp_path, name: str, data: bytes, **opts):
    """Ingest ``name`` beside a good sequence; return the bad file's outcome."""
    src = make_tree(tmp_path / "src", {"DS/S1/good_poses.npz": smplh_npz(30, seed=7), f"DS/S1/{name}": data})
    report = ingest(lib, [src], IngestOptions(**opts))
    outcomes = {Path(o.path).name: o for o in report.outcomes}
    assert outcomes["good_poses.npz"].status == "ingested", outcomes["good_poses.npz"]
    return outcomes[name]


def hands(value: float, n: int = 5) -> bytes:
    arr = np.random.default_rng(0).normal(0, 0.3, (n, 45))
    arr[2, 7] = value
    return npy_bytes(arr)


def test_stored_finite_checks_after_the_float32_conversion():
    ok = check_stored_finite(np.array([[1e30, 0.0]]), "x", None)
    assert ok.dtype == np.float32
    with pytest.raises(
        NonFiniteValues, match="x holds NaN, Inf or values beyond float32 range in 1 row.s., first at row 1"
    ):
        check_stored_finite(np.array([[0.0, 0.0], [1e300, 0.0]]), "x", None)


def test_bound_names_the_row_and_the_angle():
    rot = np.zeros((4, 6))
    rot[3, 3:6] = [0.0, 20.0, 0.0]  # 20 rad about y in the second joint of row 3
    with pytest.raises(BadShape, match="pose: rotation angle 20 rad at row 3 is beyond the plausible 12.57 rad"):
        check_bound(rot, 4 * np.pi, "pose", "rad", None, per=3)
    check_bound(np.full((2, 6), 1.5), 4 * np.pi, "pose", "rad", None, per=3)  # |(1.5,1.5,1.5)| = 2.6 rad


@pytest.mark.parametrize(
    "value, cls, fragment",
    [(1e300, "NonFiniteValues", "beyond float32 range"), (40.0, "BadShape", "rotation angle 40 rad at row 2")],
)
def test_mano_hands_beyond_range_are_rejected(lib, tmp_path, value, cls, fragment):
    o = run_one(lib, tmp_path, "h___L.npy", hands(value))
    assert (o.status, o.error) == ("rejected", cls) and fragment in o.message, o


@pytest.mark.parametrize(
    "weights, cls, fragment",
    [(1e300, "NonFiniteValues", "weights holds NaN, Inf or values beyond float32"), (50.0, "BadShape", "value 50")],
)
def test_expression_weights_beyond_range_are_rejected(lib, tmp_path, weights, cls, fragment):
    w = np.random.default_rng(1).uniform(0, 1, (6, 3))
    w[4, 1] = weights
    data = npz_bytes({"weights": w, "names": np.array(["jawOpen", "eyeBlinkLeft", "mouthSmileLeft"])})
    o = run_one(lib, tmp_path, "faces.npz", data)
    assert (o.status, o.error) == ("rejected", cls) and fragment in o.message, o


@pytest.mark.parametrize(
    "override, cls, fragment",
    [
        ({"poses": np.full((30, 156), 1e308)}, "NonFiniteValues", "pose holds NaN, Inf or values beyond float32"),
        ({"poses": np.full((30, 156), 2**63, dtype=np.uint64)}, "BadShape", "rotation angle"),
        ({"trans": np.full((30, 3), 1e6)}, "BadShape", "trans: value 1e+06 m at row 0"),
        ({"betas": np.full(16, 1e4)}, "BadShape", "betas: value 1e+04 sd"),
        ({"mocap_framerate": np.array(0.005)}, "BadFrameRate", "less than 1"),
        ({"mocap_framerate": np.array(1e-300)}, "BadFrameRate", "less than 1"),
        ({"mocap_framerate": np.array(5000.0)}, "BadFrameRate", "more than 1000"),
    ],
    ids=["1e308", "uint64", "trans", "betas", "0.005fps", "1e-300fps", "5000fps"],
)
def test_absurd_sequences_are_rejected(lib, tmp_path, override, cls, fragment):
    o = run_one(lib, tmp_path, "bad_poses.npz", npz_bytes(smplh_npz(30, **override)))
    assert (o.status, o.error) == ("rejected", cls) and fragment in o.message, o


def test_real_looking_rotations_pass_the_bound():
    # AMASS root orientations wrap past pi; 4*pi leaves room for unnormalised axis-angles.
    rng = np.random.default_rng(0)
    axis = rng.normal(size=(200, 52, 3))
    axis /= np.linalg.norm(axis, axis=2, keepdims=True)
    check_bound((axis * rng.uniform(0, 2 * np.pi, (200, 52, 1))).reshape(200, -1), 4 * np.pi, "pose", "rad", None, 3)


def test_resampled_frames_over_max_frames_are_rejected(lib, tmp_path):
    data = npz_bytes(smplh_npz(40, fps=1.0))  # 39 s at 1 fps -> 1,171 frames at 30 fps
    o = run_one(lib, tmp_path, "slow_poses.npz", data, max_frames=1000)
    assert (o.status, o.error) == ("rejected", "BadShape")
    assert "would store 1,171 frames, more than --max-frames 1,000" in o.message


def test_pickle_of_an_array_made_from_a_shape_is_refused(lib, tmp_path):
    # protocol 0: numpy.ndarray((1000000, 165)) called directly, no data in the pickle
    data = b"cnumpy\nndarray\n((I1000000\nI165\nttR."
    obj = pickle.loads(data)
    assert obj.shape == (1000000, 165) and len(data) < 140
    o = run_one(lib, tmp_path, "bomb.pkl", b"(dp0\nVfullpose\np1\n" + data[:-1] + b"s.")
    assert (o.status, o.error) == ("rejected", "UnreadableFile"), o
    assert "arrays made from a shape" in o.message


def _zip_bomb(member_bytes: int) -> bytes:
    """An npz whose 'poses' member inflates to ``member_bytes`` of zeros (valid npy header)."""
    buf = io.BytesIO()
    frames = member_bytes // (156 * 8)
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (frames, 156)})
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        with zf.open("poses.npy", "w", force_zip64=True) as fh:
            fh.write(header.getvalue())
            chunk = bytes(1 << 22)
            left = frames * 156 * 8
            while left:
                fh.write(chunk[: min(left, len(chunk))])
                left -= min(left, len(chunk))
        for key, arr in (("trans", np.zeros((frames, 3))), ("mocap_framerate", np.array(30.0))):
            zf.writestr(key + ".npy", npy_bytes(arr))
    return buf.getvalue()


def test_npz_zip_bomb_is_refused_from_the_directory(lib, tmp_path):
    data = _zip_bomb(300 << 20)
    assert len(data) < 2 << 20  # ~300 MiB of zeros in well under 2 MB
    o = run_one(lib, tmp_path, "bomb_poses.npz", data)
    assert (o.status, o.error) == ("rejected", "UnreadableFile"), o
    assert "uncompressed" in o.message and "more than the" in o.message


def test_compressed_member_header_claiming_more_than_its_size_is_refused(lib, tmp_path):
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**9, 156)})
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("poses.npy", header.getvalue() + bytes(1000))
        zf.writestr("trans.npy", npy_bytes(np.zeros((3, 3))))
        zf.writestr("mocap_framerate.npy", npy_bytes(np.array(30.0)))
    o = run_one(lib, tmp_path, "claim_poses.npz", buf.getvalue())
    assert (o.status, o.error) == ("rejected", "UnreadableFile"), o
    assert "member 'poses' claims 1,248,000,000,000 bytes" in o.message


def test_npy_header_over_10kb_is_reported_as_such(lib, tmp_path):
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (2, 45)})
    big = header.getvalue()
    dict_text = big[10:].rstrip(b"\n ").rstrip(b"}") + b", " + b"'pad': '" + b"x" * 12000 + b"'}"
    padded = dict_text + b" " * ((-(10 + len(dict_text) + 1)) % 64) + b"\n"
    data = b"\x93NUMPY\x02\x00" + len(padded).to_bytes(4, "little") + padded + bytes(2 * 45 * 8)
    o = run_one(lib, tmp_path, "big___L.npy", data)
    assert (o.status, o.error) == ("rejected", "UnreadableFile"), o
    assert "npy header is longer than the 10,000 bytes" in o.message and "object array" not in o.message


def test_qa_checks_stored_hand_and_expression_libraries(lib, tmp_path):
    from assetkit.poses.catalog import read_catalog
    from assetkit.qa.run import run_qa

    w = np.random.default_rng(1).uniform(0, 1, (6, 2))
    src = make_tree(
        tmp_path / "src",
        {
            "DS/S1/h___L.npy": hands(0.5),
            "DS/S1/faces.npz": {"weights": w, "names": np.array(["jawOpen", "eyeBlinkLeft"])},
        },
    )
    assert ingest(lib, [src]).ok
    assert not [f for f in run_qa(lib, ["poses.library-values"]).findings if f.outcome == "failed"]
    libs = read_catalog(lib).libraries
    hand = next(e for e in libs.values() if e.kind == "hands")
    expr = next(e for e in libs.values() if e.kind == "expressions")
    arr = np.load(lib.root / hand.data_path)
    arr[1, 4] = np.inf  # bit rot or a foreign writer after ingest
    np.save(lib.root / hand.data_path, arr)
    np.savez(lib.root / expr.data_path, weights=(w * 100).astype(np.float32))
    failed = {f.asset: f.message for f in run_qa(lib, ["poses.library-values"]).findings if f.outcome == "failed"}
    assert len(failed) == 2, failed
    assert any("hand poses holds NaN, Inf" in m for m in failed.values())
    assert any("weights: value" in m and "beyond the plausible 10" in m for m in failed.values())


@pytest.mark.parametrize("reader, member", [("model", "v_template.npy"), ("faces", "coefficients.npy")])
def test_identity_npz_zip_bombs_are_refused(tmp_path, reader, member):
    """The identity domain's npz inputs (SMPL-H shape models, face tables) get the same
    archive budget as mocap files, and the same regular-file guard (a FIFO is refused)."""
    import os

    from assetkit.errors import NotAFile, UnreadableFile
    from assetkit.identity.face_gaussians import read_face_table
    from assetkit.identity.smplh_model import read_shape_model

    read = read_shape_model if reader == "model" else read_face_table
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        with zf.open(member, "w", force_zip64=True) as fh:
            for _ in range(75):
                fh.write(bytes(4 << 20))  # 300 MiB of zeros
    path = tmp_path / "bomb.npz"
    path.write_bytes(buf.getvalue())
    with pytest.raises(UnreadableFile, match="uncompressed, claims 314,572,800 bytes"):
        read(path)
    fifo = tmp_path / "fifo.npz"
    os.mkfifo(fifo)
    with pytest.raises(NotAFile, match="not a regular file"):
        read(fifo)
