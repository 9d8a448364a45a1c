"""Every bad-input kind of the pose ingest: each file rejected with its error class and a
one-line message naming it, the rest still ingested, a summary and a non-zero CLI exit."""

from __future__ import annotations

import builtins
import errno
import os
import pickle
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from assetkit import errors as E
from assetkit.cli import app
from assetkit.ingest import IngestOptions, ingest
from assetkit.library import Library
from assetkit.poses.catalog import read_catalog
from tests.conftest import make_tree, smplh_npz, smplx_npz
from tests.pose_fixtures import livelink_csv, mosh_stageii, npy_bytes, npz_bytes, py2_pickle


def good(seed=0, **kw) -> bytes:
    return npz_bytes(smplh_npz(frames=12, seed=seed, **kw))


def with_(base: dict, **kw) -> bytes:
    d = dict(base)
    for k, v in kw.items():
        if v is None:
            d.pop(k, None)
        else:
            d[k] = v
    return npz_bytes(d)


H = smplh_npz(frames=12)
X = smplx_npz(frames=12)
NAN_POSES = H["poses"].copy()
NAN_POSES[5, 7] = np.nan
INF_TRANS = H["trans"].copy()
INF_TRANS[3, 1] = np.inf


def _obj_array() -> bytes:
    d = dict(H)
    d["poses"] = np.array([H["poses"][0].tolist()] * 12, dtype=object)
    return npz_bytes(d)


def _truncated() -> bytes:
    b = good()
    return b[: len(b) // 2]


def _bad_crc() -> bytes:
    b = bytearray(good())
    b[b.find(b"poses.npy") + 500] ^= 0xFF
    return bytes(b)


class _Marker:
    """Pickles to a call that would create ``path``: must never run."""

    def __init__(self, path: Path, how: str):
        self.path, self.how = path, how

    def __reduce__(self):
        if self.how == "open":
            return (open, (str(self.path), "w"))
        if self.how == "system":
            return (os.system, (f"touch {self.path}",))
        return (exec, (f"open({str(self.path)!r}, 'w').close()",))


class _Plain:
    pass


def _py2_eval_pickle() -> bytes:
    return b"c__builtin__\neval\n(S'1+1'\ntR."


# name, contents, error class, message fragment
CASES = [
    ("not_zip_poses.npz", b"this is plain text, not a zip", E.UnreadableFile, "not a zip archive"),
    ("truncated_poses.npz", _truncated(), E.UnreadableFile, "truncated or corrupt npz"),
    ("crc_poses.npz", _bad_crc(), E.UnreadableFile, "'poses' is truncated or corrupt"),
    ("object_poses.npz", _obj_array(), E.UnreadableFile, "object array"),
    ("no_trans_poses.npz", with_(H, trans=None), E.MissingKey, "missing key 'trans'"),
    ("no_poses_stageii.npz", with_(X, poses=None, root_orient=None), E.MissingKey, "missing key 'root_orient'"),
    ("smpl72_poses.npz", with_(H, poses=np.zeros((12, 72))), E.BadShape, "72 is SMPL"),
    ("pca99_poses.npz", with_(H, poses=np.zeros((12, 99))), E.BadShape, "99 looks like SMPL+H with PCA"),
    ("x165_poses.npz", with_(H, poses=np.zeros((12, 165))), E.BadShape, "width 165 (SMPL-X)"),
    (
        "h156_stageii.npz",
        with_(X, poses=np.zeros((12, 156))),
        E.BadShape,
        "width 156 but the SMPL-X split keys need 165",
    ),
    (
        "plain156_stageii.npz",
        with_(X, poses=np.zeros((12, 156)), root_orient=None, pose_body=None),
        E.BadShape,
        "156 is SMPL+H; expected 165",
    ),
    ("poses1d_poses.npz", with_(H, poses=np.zeros(156)), E.BadShape, "expected (frames, width)"),
    ("string_poses.npz", with_(H, poses=np.array([["a"] * 156] * 2)), E.BadShape, "expected numbers"),
    ("trans_mismatch_poses.npz", with_(H, trans=np.zeros((11, 3))), E.BadShape, "trans has 11 frames but poses has 12"),
    ("hand_width_stageii.npz", with_(X, pose_hand=np.zeros((12, 45))), E.BadShape, "pose_hand has shape (12, 45)"),
    ("zero_poses.npz", with_(H, poses=np.zeros((0, 156)), trans=np.zeros((0, 3))), E.EmptySequence, "zero frames"),
    ("nan_poses.npz", with_(H, poses=NAN_POSES), E.NonFiniteValues, "NaN or Inf in 1 row(s), first at row 5"),
    ("inf_poses.npz", with_(H, trans=INF_TRANS), E.NonFiniteValues, "trans holds NaN or Inf"),
    ("nanbetas_poses.npz", with_(H, betas=np.full(16, np.nan)), E.NonFiniteValues, "betas"),
    ("fps0_poses.npz", with_(H, mocap_framerate=np.array(0.0)), E.BadFrameRate, "not a positive number"),
    ("fpsneg_poses.npz", with_(H, mocap_framerate=np.array(-60.0)), E.BadFrameRate, "not a positive number"),
    ("fpsnan_poses.npz", with_(H, mocap_framerate=np.array(np.nan)), E.BadFrameRate, "not a positive number"),
    ("fpsabsurd_poses.npz", with_(H, mocap_framerate=np.array(1.7e9)), E.BadFrameRate, "implausible"),
    ("fpstext_poses.npz", with_(H, mocap_framerate=np.array("sixty")), E.BadFrameRate, "not a number"),
    ("nofps_poses.npz", with_(H, mocap_framerate=None), E.MissingKey, "pass --source-fps"),
    ("gender_poses.npz", with_(H, gender=np.array("robot")), E.UnknownGender, "gender 'robot' is not one of"),
    ("gender_bytes_poses.npz", with_(H, gender=np.array(b"m")), E.UnknownGender, "gender 'm'"),
    ("gender_vec_poses.npz", with_(H, gender=np.array(["male", "female"])), E.BadShape, "single string"),
    ("model_stageii.npz", with_(X, surface_model_type=np.array("mano")), E.UnsupportedFormat, "'mano' is not"),
    ("empty_poses.npz", b"", E.EmptyFile, "empty (0 bytes)"),
    ("empty.pkl", b"", E.EmptyFile, "empty (0 bytes)"),
    ("truncated.pkl", pickle.dumps(mosh_stageii())[:200], E.UnreadableFile, "not a readable pickle"),
    ("eval_py2.pkl", _py2_eval_pickle(), E.UnsafePickle, "__builtin__.eval"),
    ("plain_obj.pkl", pickle.dumps(_Plain(), protocol=0), E.UnsafePickle, "test_ingest_errors._Plain"),
    ("width_mosh.pkl", pickle.dumps(mosh_stageii(width=99)), E.BadShape, "fullpose has width 99"),
    ("nofps_mosh.pkl", pickle.dumps({**mosh_stageii(), "stageii_debug_details": {}}), E.MissingKey, "mocap_frame_rate"),
    ("trunc___L.npy", npy_bytes(np.zeros((4, 45)))[:150], E.UnreadableFile, "truncated or corrupt .npy"),
    ("noheader___L.npy", b"\x00" * 64, E.UnreadableFile, "no NumPy .npy header"),
    ("obj___R.npy", npy_bytes(np.array([None] * 45, dtype=object).reshape(1, 45)), E.UnreadableFile, "object array"),
    ("nan___R.npy", npy_bytes(np.full((3, 45), np.nan)), E.NonFiniteValues, "hand poses"),
    ("empty___R.npy", npy_bytes(np.zeros((0, 45))), E.EmptySequence, "zero frames"),
    (
        "expr_names.npz",
        npz_bytes({"weights": np.zeros((4, 3)), "names": np.array(["a", "b"])}),
        E.BadShape,
        "names has 2 entries, weights 3 columns",
    ),
    ("bad_row.csv", livelink_csv(frames=3) + "1,2,3\n", E.BadShape, "row 5 has 3 fields"),
    (
        "nan_row.csv",
        livelink_csv(frames=2).replace("1.000000", "nan"),
        E.NonFiniteValues,
        "blendshape values hold NaN or Inf",
    ),
    ("short.csv", "Timecode,BlendShapeCount,EyeBlinkLeft\n", E.MissingKey, "lacks 51 ARKit blendshape"),
    ("unknown.npz", npz_bytes({"foo": np.zeros(3)}), E.UnsupportedFormat, "no pose data assetkit recognises"),
]


@pytest.fixture
def lib(tmp_path) -> Library:
    return Library(tmp_path / "lib")


def _one(lib: Library, path: Path, **opts):
    report = ingest(lib, [path], IngestOptions(**opts))
    assert len(report.outcomes) == 1, report.outcomes
    return report.outcomes[0]


@pytest.mark.parametrize("name, data, cls, fragment", CASES, ids=[c[0] for c in CASES])
def test_bad_file_is_rejected_with_its_error(tmp_path, lib, name, data, cls, fragment):
    src = make_tree(tmp_path / "src", {f"DS/S1/{name}": data})
    o = _one(lib, src)
    assert o.status == "rejected"
    assert o.error == cls.__name__, o
    assert o.path == str(src / "DS/S1" / name)
    assert fragment in o.message, o.message
    assert "\n" not in o.message and "Traceback" not in o.message
    assert issubclass(cls, E.AssetkitError)
    assert read_catalog(lib).sequences == {}


def test_every_error_class_used_is_an_assetkit_error_with_docstring():
    for _, _, cls, _ in CASES:
        assert issubclass(cls, E.AssetkitError) and cls.__doc__


@pytest.mark.parametrize("how", ["open", "system", "exec"])
@pytest.mark.parametrize("protocol", [0, 2, pickle.HIGHEST_PROTOCOL])
def test_pickle_payload_never_runs(tmp_path, lib, how, protocol):
    marker = tmp_path / f"pwned-{how}-{protocol}"
    payload = {**mosh_stageii(), "extra": _Marker(marker, how)}
    src = make_tree(tmp_path / "src", {"DS/S1/evil_stageii.pkl": pickle.dumps(payload, protocol=protocol)})
    o = _one(lib, src)
    assert (o.status, o.error) == ("rejected", "UnsafePickle")
    assert "refused without running it" in o.message
    assert not marker.exists()


def test_py2_pickle_payload_never_runs(tmp_path, lib):
    marker = tmp_path / "pwned-py2"
    data = py2_pickle({"pose_est_fullposes": np.zeros((2, 156)), "x": _Marker(marker, "system")}, protocol=0)
    assert b"system" in data
    src = make_tree(tmp_path / "src", {"old.pkl": data})
    assert _one(lib, src / "old.pkl").error == "UnsafePickle"
    assert not marker.exists()


def test_pickle_is_recognised_by_its_header_whatever_its_name(tmp_path, lib):
    marker = tmp_path / "pwned-renamed"
    src = make_tree(tmp_path / "src", {"DS/S1/innocent_poses.npz": pickle.dumps(_Marker(marker, "system"))})
    o = _one(lib, src)
    assert o.error == "UnsafePickle" and not marker.exists()


def test_directory_named_like_a_file_is_rejected(tmp_path, lib):
    src = tmp_path / "src"
    (src / "DS/S1/walk_poses.npz").mkdir(parents=True)
    (src / "DS/S1/take.pkl").mkdir(parents=True)
    report = ingest(lib, [src])
    assert [(o.status, o.error, Path(o.path).name) for o in report.outcomes] == [
        ("rejected", "NotAFile", "take.pkl"),
        ("rejected", "NotAFile", "walk_poses.npz"),
    ]
    assert all("is a directory, but named like a" in o.message for o in report.outcomes)


def test_directory_named_like_a_file_given_directly_is_rejected(tmp_path, lib):
    d = tmp_path / "walk_poses.npz"
    d.mkdir()
    o = _one(lib, d)
    assert (o.status, o.error) == ("rejected", "NotAFile") and "is a directory" in o.message


def test_missing_source_is_refused_before_anything_is_created(tmp_path, lib):
    with pytest.raises(E.BadArgument, match="source path does not exist: .*nope_poses.npz; nothing was ingested"):
        ingest(lib, [tmp_path / "nope_poses.npz"])
    assert not lib.root.exists()


def _deny_open(monkeypatch, name: str, err: int):
    real_open = builtins.open

    def fake_open(file, *args, **kwargs):
        if isinstance(file, (str, os.PathLike)) and Path(file).name == name:
            raise (
                OSError(err, os.strerror(err), str(file))
                if err != errno.EACCES
                else PermissionError(err, os.strerror(err), str(file))
            )
        return real_open(file, *args, **kwargs)

    real_os_open = os.open

    def fake_os_open(file, flags, *args, **kwargs):  # the read guard (assetkit.safe_io) opens with os.open
        if isinstance(file, (str, os.PathLike)) and Path(file).name == name:
            fake_open(file)
        return real_os_open(file, flags, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", fake_open)
    monkeypatch.setattr(os, "open", fake_os_open)


@pytest.mark.parametrize("err, fragment", [(errno.EACCES, "permission denied"), (errno.EIO, "cannot be read")])
def test_unreadable_file_is_rejected_and_others_ingested(tmp_path, lib, monkeypatch, err, fragment):
    # Tests run as root, so chmod 000 would not stop reads: fail at the open() boundary instead.
    src = make_tree(tmp_path / "src", {"DS/S1/locked_poses.npz": good(1), "DS/S1/fine_poses.npz": good(2)})
    _deny_open(monkeypatch, "locked_poses.npz", err)
    report = ingest(lib, [src])
    by_name = {Path(o.path).name: o for o in report.outcomes}
    assert by_name["locked_poses.npz"].status == "rejected"
    assert by_name["locked_poses.npz"].error == "UnreadableFile"
    assert fragment in by_name["locked_poses.npz"].message
    assert by_name["fine_poses.npz"].status == "ingested"


def test_unreadable_folder_is_rejected(tmp_path, lib, monkeypatch):
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": good(), "DS/S2/b_poses.npz": good(1)})
    real_iterdir = Path.iterdir

    def fake_iterdir(self):
        if self.name == "S2":
            raise PermissionError(errno.EACCES, "Permission denied", str(self))
        return real_iterdir(self)

    monkeypatch.setattr(Path, "iterdir", fake_iterdir)
    report = ingest(lib, [src])
    assert report.counts == {"ingested": 1, "rejected": 1}
    assert report.rejected[0].path.endswith("S2") and "cannot be listed" in report.rejected[0].message


def test_duplicate_sequence_ids_are_rejected(tmp_path, lib):
    src = make_tree(tmp_path / "src", {"DS/S1/walk.npz": good(1), "DS/S1/walk.pkl": pickle.dumps(mosh_stageii())})
    report = ingest(lib, [src])
    assert report.counts == {"ingested": 1, "rejected": 1}
    assert report.rejected[0].error == "DuplicateAsset" and "--dataset" in report.rejected[0].message


def test_non_pose_files_are_ignored_not_rejected(tmp_path, lib):
    src = make_tree(tmp_path / "src", {"DS/README.txt": "notes", "DS/S1/a_poses.npz": good(), "DS/.hidden.npz": b"x"})
    report = ingest(lib, [src])
    assert report.counts == {"ignored": 1, "ingested": 1}


@pytest.mark.parametrize(
    "opts, fragment",
    [
        ({"fps": 0.0}, "--fps"),
        ({"fps": float("nan")}, "--fps"),
        ({"fps": 5000.0}, "--fps"),
        ({"source_fps": -1.0}, "--source-fps"),
    ],
)
def test_bad_options_raise_bad_argument(tmp_path, lib, opts, fragment):
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": good()})
    with pytest.raises(E.BadArgument, match=fragment):
        ingest(lib, [src], IngestOptions(**opts))


# --- the CLI: the rest is ingested, one line per rejected file, a summary, exit 1 ------------
def test_cli_rejects_bad_files_ingests_the_rest(tmp_path, monkeypatch):
    spec = {f"DS/S1/{name}": data for name, data, _, _ in CASES}
    spec["DS/S1/good1_poses.npz"] = good(1)
    spec["DS/S2/good2_stageii.npz"] = npz_bytes(smplx_npz(frames=8))
    spec["DS/S3/good3.pkl"] = py2_pickle(
        {
            "pose_est_fullposes": np.zeros((6, 156)),
            "pose_est_trans": np.zeros((6, 3)),
            "shape_est_betas": np.zeros(10),
            "mocap_framerate": 60.0,
        },
        2,
    )
    marker = tmp_path / "pwned-cli"
    spec["DS/S1/evil.pkl"] = pickle.dumps(_Marker(marker, "system"))
    src = make_tree(tmp_path / "src", spec)
    (src / "DS/S1/dir_poses.npz").mkdir()
    libdir = tmp_path / "lib"
    result = CliRunner().invoke(app, ["ingest", str(src), "--library", str(libdir)])
    assert result.exit_code == 1, result.output
    lines = result.stderr.splitlines()
    rejected = [ln for ln in lines if ln.startswith("rejected: ")]
    n_bad = len(CASES) + 2  # + evil.pkl + the directory
    assert len(rejected) == n_bad
    for name, *_ in CASES:
        assert sum(f"/DS/S1/{name}: " in ln for ln in rejected) == 1, name
    assert "Traceback" not in result.stderr and "Traceback" not in result.stdout
    assert f"3 ingested, 0 unchanged, {n_bad} rejected" in result.stdout
    assert "rejected by reason: " in result.stdout and "UnsafePickle 3" in result.stdout
    assert not marker.exists()
    cat = read_catalog(Library(libdir))
    assert sorted(cat.sequences) == ["DS/S1/good1_poses", "DS/S2/good2_stageii", "DS/S3/good3"]


def test_cli_json_report_lists_rejections(tmp_path):
    import json

    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": good(), "DS/S1/b_poses.npz": b""})
    result = CliRunner().invoke(app, ["ingest", str(src), "-L", str(tmp_path / "lib"), "--json"])
    assert result.exit_code == 1
    out = json.loads(result.stdout)
    assert out["counts"] == {"ingested": 1, "rejected": 1}
    bad = [o for o in out["outcomes"] if o["status"] == "rejected"]
    assert bad[0]["error"] == "EmptyFile" and bad[0]["path"].endswith("b_poses.npz")
    rejected = [ln for ln in result.stderr.splitlines() if ln.startswith("rejected")]
    assert rejected == [f"rejected: {src / 'DS/S1/b_poses.npz'}: file is empty (0 bytes)"]


def test_cli_bad_option_exits_2_without_traceback(tmp_path):
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": good()})
    result = CliRunner().invoke(app, ["ingest", str(src), "-L", str(tmp_path / "lib"), "--fps", "0"])
    assert result.exit_code == 2
    assert result.stderr.startswith("error: --fps must be in (0, 1000]") and "Traceback" not in result.stderr
    assert result.stdout == ""


# --- found while testing: inputs that used to end the run with a traceback -------------------
def _unknown_compression() -> bytes:
    b = bytearray(good())
    for magic, field in ((b"PK\x03\x04", 8), (b"PK\x01\x02", 10)):  # local and central headers
        i = b.find(magic)
        while i >= 0:
            b[i + field : i + field + 2] = (99).to_bytes(2, "little")
            i = b.find(magic, i + 4)
    return bytes(b)


@pytest.mark.parametrize(
    "name, data, cls, fragment",
    [
        (
            "ragged.pkl",
            pickle.dumps({"fullpose": [[1.0, 2.0], [3.0]], "trans": [[0.0] * 3], "mocap_frame_rate": 30.0}),
            E.BadShape,
            "fullpose is not a regular array",
        ),
        ("method99_poses.npz", _unknown_compression(), E.UnreadableFile, "cannot be decoded"),
    ],
)
def test_inputs_that_crashed_are_rejected(tmp_path, lib, name, data, cls, fragment):
    src = make_tree(tmp_path / "src", {f"DS/S1/{name}": data, "DS/S1/ok_poses.npz": good()})
    report = ingest(lib, [src])
    assert report.counts == {"ingested": 1, "rejected": 1}
    (o,) = report.rejected
    assert (o.error, Path(o.path).name) == (cls.__name__, name) and fragment in o.message


def test_unexpected_reader_exception_is_a_rejection_not_a_crash(tmp_path, lib, monkeypatch):
    from assetkit.poses import prepare as pose_prepare

    real = pose_prepare.read_source

    def flaky(path, data, **kw):
        if path.name == "boom_poses.npz":
            raise ZeroDivisionError("simulated reader bug")
        return real(path, data, **kw)

    monkeypatch.setattr(pose_prepare, "read_source", flaky)
    src = make_tree(tmp_path / "src", {"DS/S1/boom_poses.npz": good(), "DS/S1/ok_poses.npz": good(1)})
    report = ingest(lib, [src])
    assert report.counts == {"ingested": 1, "rejected": 1}
    assert report.rejected[0].message == "could not be read (ZeroDivisionError: simulated reader bug)"


def test_symlink_loop_and_broken_symlink(tmp_path, lib):
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": good()})
    (src / "DS/S1/loop").symlink_to("..")
    (src / "DS/S1/gone_poses.npz").symlink_to(tmp_path / "nowhere.npz")
    (src / "DS/alias").symlink_to("S1")  # a second path to one folder
    report = ingest(lib, [src])
    by_name = {Path(o.path).name: o for o in report.outcomes}
    assert report.counts == {"ignored": 2, "ingested": 1, "rejected": 1}
    assert (by_name["gone_poses.npz"].error, by_name["gone_poses.npz"].message) == ("NotAFile", "broken symlink")
    assert by_name["loop"].status == "ignored" and by_name["alias"].status == "ignored"
    assert sorted(read_catalog(lib).sequences) == ["DS/S1/a_poses"]


def test_cli_unwritable_library_exits_2_without_traceback(tmp_path):
    src = make_tree(tmp_path / "src", {"DS/S1/a_poses.npz": good()})
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    result = CliRunner().invoke(app, ["ingest", str(src), "-L", str(blocker / "lib")])
    assert result.exit_code == 2
    assert result.stderr.strip().endswith("Not a directory") and result.stderr.startswith("error: ")
    assert "Traceback" not in result.stderr
