"""``sample-poses``: weighting effects, splicing, expressions, final values, determinism, schema,
metadata, streaming formats and bad arguments."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.errors import AssetkitWarning, BadArgument, EmptyLibrary
from assetkit.layout import ensure_layout
from assetkit.library import Library
from assetkit.poses import layout as L
from assetkit.poses.features import mean_joint_angle
from assetkit.poses.frames import FrameIndex
from assetkit.poses.mirror import mirror_hand, mirror_pose
from assetkit.poses.sample import PoseSampleParams, sample_poses
from assetkit.schema import TABLE_SCHEMA_VERSIONS
from assetkit.tables import read_metadata
from tests.sampling_fixtures import build_library, expression_library, known_tpose_mask, left_bank, right_bank


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return build_library(tmp_path_factory.mktemp("sample"))


def _sample(lib, tmp_path, name="t.parquet", **kw):
    params = PoseSampleParams(**{"n": 4000, "components": 6, **kw})
    result = sample_poses(lib, params, tmp_path / name)
    return result, pq.read_table(tmp_path / name)


def _arr(table, col):
    return np.asarray(table.column(col).combine_chunks().flatten()).reshape(table.num_rows, -1)


def test_tpose_share_reduced(lib, tmp_path):
    truth = known_tpose_mask(lib)
    result, t = _sample(lib, tmp_path, tpose_weight=0.05, interest_power=0.0, mirror_prob=0.0)
    frac_frames = truth.mean()
    idx = FrameIndex.open(lib)
    seq_pos = {e.sequence_id: i for i, e in enumerate(idx.sequences)}
    g = idx.offsets[[seq_pos[s] for s in t.column("sequence_id").to_pylist()]] + np.asarray(t.column("frame"))
    sampled_truth = truth[g].mean()
    # c = 0.05 with p = 0: the T-pose share falls from ~34% of frames to ~2.6% of samples.
    expect = 0.05 * frac_frames / (0.05 * frac_frames + (1 - frac_frames))
    assert sampled_truth == pytest.approx(expect, abs=0.015)
    assert result.weight_summary["tpose_share_before"] == pytest.approx(frac_frames, abs=0.02)
    assert result.weight_summary["tpose_share_after"] == pytest.approx(expect, abs=0.01)
    assert np.asarray(t.column("is_tpose")).mean() == pytest.approx(sampled_truth, abs=0.01)
    uniform, tu = _sample(lib, tmp_path, "u.parquet", tpose_weight=1.0, interest_power=0.0)
    assert np.asarray(tu.column("is_tpose")).mean() == pytest.approx(frac_frames, abs=0.03)


def test_interest_weighting_raises_mean_joint_angle(lib, tmp_path):
    _, flat = _sample(lib, tmp_path, "a.parquet", tpose_weight=1.0, interest_power=0.0)
    _, weighted = _sample(lib, tmp_path, "b.parquet", tpose_weight=1.0, interest_power=2.0)
    m0 = mean_joint_angle(_arr(flat, "body_pose")).mean()
    m2 = mean_joint_angle(_arr(weighted, "body_pose")).mean()
    assert m2 > m0 * 1.2


def test_values_are_final_store_rows_with_mirroring_and_splicing(lib, tmp_path):
    _, t = _sample(lib, tmp_path, n=600, mirror_prob=0.5)
    idx = FrameIndex.open(lib)
    seq_pos = {e.sequence_id: i for i, e in enumerate(idx.sequences)}
    seqs = [seq_pos[s] for s in t.column("sequence_id").to_pylist()]
    g = idx.offsets[seqs] + np.asarray(t.column("frame"))
    store = idx.gather("pose", g)
    mirrored = np.asarray(t.column("mirrored"))
    assert 0.4 < mirrored.mean() < 0.6
    got = np.concatenate(
        [_arr(t, c) for c in ("root_orient", "body_pose", "left_hand_pose", "right_hand_pose", "eye_pose")], axis=1
    )
    unmirrored = np.where(mirrored[:, None], mirror_pose(got), got)
    # Root and body are the store's rows exactly; hands where captured; eyes come from expressions.
    assert np.array_equal(unmirrored[:, :66], store[:, :66])
    ls = np.array(t.column("left_hand_source").to_pylist())
    cap = ls == "captured"
    assert cap.any() and (~cap).any()
    assert np.array_equal(unmirrored[cap][:, L.LEFT_HAND], store[cap][:, L.LEFT_HAND])
    src_frame = np.asarray(t.column("source_frame"))
    assert np.array_equal(src_frame, idx.gather("source_frame", g))


def test_gather_with_one_plan_matches_each_frames_stored_row(lib):
    idx = FrameIndex.open(lib)
    frames = np.random.default_rng(5).integers(0, idx.n_frames, 3000)
    plan = idx.plan(frames)
    assert np.array_equal(plan.seq, idx.sequence_of(frames))
    seq = plan.seq
    for column in ("pose", "jaw", "trans", "source_frame", "time"):
        got = idx.gather(column, frames, plan)
        # Reference: each frame read on its own from its sequence's stored range.
        ranges = {s: idx.store.read_range(idx.sequences[s].store, column) for s in np.unique(seq)}
        expect = np.stack([ranges[s][f - idx.offsets[s]] for s, f in zip(seq, frames, strict=True)])
        assert got.dtype == expect.dtype and np.array_equal(got, expect)
        assert np.array_equal(idx.gather(column, frames), got)


def test_splicing_only_where_hands_missing_and_values_are_library_rows(lib, tmp_path):
    _, t = _sample(lib, tmp_path, n=2000, mirror_prob=0.0)
    captured_seq = np.array(["_cap_" in s for s in t.column("sequence_id").to_pylist()])
    ls = np.array(t.column("left_hand_source").to_pylist())
    rs = np.array(t.column("right_hand_source").to_pylist())
    assert (ls[captured_seq] == "captured").all() and (rs[captured_seq] == "captured").all()
    assert all(s.startswith("mano:L:") for s in ls[~captured_seq])
    assert all(s.startswith("mano:R:") for s in rs[~captured_seq])
    lh, rh = _arr(t, "left_hand_pose"), _arr(t, "right_hand_pose")
    li = np.array([int(s.split(":")[2]) for s in ls[~captured_seq]])
    ri = np.array([int(s.split(":")[2]) for s in rs[~captured_seq]])
    assert np.array_equal(lh[~captured_seq], left_bank()[li].astype(np.float32))
    assert np.array_equal(rh[~captured_seq], right_bank()[ri].astype(np.float32))
    assert len(set(li)) > 20  # drawn across the library, independently per side


def test_hand_splice_prob_replaces_captured_hands(lib, tmp_path):
    _, t = _sample(lib, tmp_path, n=3000, mirror_prob=0.0, hand_splice_prob=0.5)
    captured_seq = np.array(["_cap_" in s for s in t.column("sequence_id").to_pylist()])
    ls = np.array(t.column("left_hand_source").to_pylist())
    share = (ls[captured_seq] != "captured").mean()
    assert share == pytest.approx(0.5, abs=0.06)


def test_only_left_library_is_mirrored_for_right(tmp_path):
    lib = build_library(tmp_path, hands="left", n_seq=3)
    _, t = _sample(lib, tmp_path, n=500, components=3, mirror_prob=0.0)
    rs = np.array(t.column("right_hand_source").to_pylist())
    spliced = rs != "captured"
    assert all(s.startswith("mano:L:") for s in rs[spliced])
    ri = np.array([int(s.split(":")[2]) for s in rs[spliced]])
    assert np.allclose(_arr(t, "right_hand_pose")[spliced], mirror_hand(left_bank()[ri]).astype(np.float32))


def test_no_hand_library_keeps_own_hands_and_warns_once(tmp_path):
    lib = build_library(tmp_path, hands="none", n_seq=3)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result, t = _sample(lib, tmp_path, n=300, components=3)
    hand_warnings = [w for w in caught if issubclass(w.category, AssetkitWarning) and "hand library" in str(w.message)]
    assert len(hand_warnings) == 1
    assert set(t.column("left_hand_source").to_pylist()) == {"captured"}
    assert result.warnings


def test_expression_weighting(lib, tmp_path):
    result, t = _sample(lib, tmp_path, n=6000, expression_power=1.0)
    ids = t.column("expression_id").to_pylist()
    frames = np.array([int(s.rsplit(":", 1)[1]) for s in ids])
    assert (frames >= 10).all()  # rows 0..9 have zero activation: never drawn with power 1
    w = expression_library()["weights"]
    act = np.abs(w).mean(axis=1)
    expected = act / act.sum()
    observed = np.bincount(frames, minlength=w.shape[0]) / frames.size
    assert np.abs(observed - expected).max() < 0.01
    assert np.allclose(_arr(t, "expression"), w[frames].astype(np.float32))
    # Eye pose and jaw come from the expression frame (the library has them).
    unm = ~np.asarray(t.column("mirrored"))
    lib_eye = expression_library()["eye_pose"][frames].astype(np.float32)
    assert np.array_equal(_arr(t, "eye_pose")[unm], lib_eye[unm])
    _, tu = _sample(lib, tmp_path, "u.parquet", n=3000, expression_power=0.0)
    fu = np.array([int(s.rsplit(":", 1)[1]) for s in tu.column("expression_id").to_pylist()])
    assert (fu < 10).any()
    assert read_metadata(tmp_path / "t.parquet")["expression_names"] == [f"shape{i}" for i in range(4)]


def test_deterministic_bytes_and_seed_changes_output(lib, tmp_path):
    sample_poses(lib, PoseSampleParams(n=1500, seed=7, components=6), tmp_path / "a.parquet")
    sample_poses(lib, PoseSampleParams(n=1500, seed=7, components=6), tmp_path / "b.parquet")
    sample_poses(lib, PoseSampleParams(n=1500, seed=8, components=6), tmp_path / "c.parquet")
    a, b, c = ((tmp_path / f"{x}.parquet").read_bytes() for x in "abc")
    assert a == b
    assert a != c


def test_schema_and_metadata(lib, tmp_path):
    result, t = _sample(lib, tmp_path, n=100, seed=3)
    s = t.schema
    for col, width in (
        ("root_orient", 3),
        ("body_pose", 63),
        ("left_hand_pose", 45),
        ("right_hand_pose", 45),
        ("eye_pose", 6),
        ("trans", 3),
        ("expression", 4),
    ):
        assert s.field(col).type == pa.list_(pa.float32(), width), col
    assert s.field("sample_id").type == pa.int64() and s.field("pose_class").type == pa.int32()
    for col in ("dataset", "sequence_id", "source_file", "left_hand_source", "expression_id"):
        assert s.field(col).type == pa.string()
    assert t.column("sample_id").to_pylist() == list(range(100))
    assert set(t.column("source_file").to_pylist()) <= {e.source_file for e in FrameIndex.open(lib).sequences}
    meta = read_metadata(tmp_path / "t.parquet")
    assert meta["table"] == "poses" and meta["schema_version"] == TABLE_SCHEMA_VERSIONS["poses"] == 3
    assert meta["seed"] == 3
    assert meta["library_content_hash"] == lib.content_hash()
    assert meta["parameters"]["n"] == 100 and meta["parameters"]["mirror_prob"] == 0.5
    assert sum(meta["counts_per_class"].values()) == 100
    assert sum(meta["counts_per_dataset"].values()) == 100
    assert set(meta["counts_per_dataset"]) == {"DSA", "DSB"}
    pc = meta["pose_classes"]
    assert pc["tpose_classes"] and pc["tpose_threshold"] == 0.75
    assert {c["class"] for c in pc["tpose_components"]} == set(pc["tpose_classes"])
    assert all(c["rest_distance"] <= 0.75 for c in pc["tpose_components"])
    w = np.asarray(t.column("weight"))
    assert (w > 0).all() and (w < 1).all()


@pytest.mark.parametrize("fmt", ["csv", "jsonl"])
def test_text_formats_carry_metadata_sidecar(lib, tmp_path, fmt):
    out = tmp_path / f"t.{fmt}"
    sample_poses(lib, PoseSampleParams(n=50, components=6), out)
    lines = out.read_text().splitlines()
    if fmt == "csv":
        assert lines[0].startswith("sample_id,dataset,sequence_id") and len(lines) == 51
    else:
        row = json.loads(lines[0])
        assert len(row["body_pose"]) == 63 and len(lines) == 50
    assert read_metadata(out)["parameters"]["n"] == 50


@pytest.mark.parametrize(
    "kwargs, text",
    [
        ({"n": 0}, "--n must be a positive integer"),
        ({"n": -5}, "--n must be a positive integer"),
        ({"mirror_prob": 1.5}, "mirror-prob must be a probability"),
        ({"hand_splice_prob": -0.1}, "hand-splice-prob must be a probability"),
        ({"mirror_prob": float("nan")}, "mirror-prob"),
        ({"seed": -1}, "seed"),
        ({"balance": "x"}, "balance"),
        ({"expression_power": -1.0}, "expression-power"),
    ],
)
def test_bad_arguments(lib, tmp_path, kwargs, text):
    with pytest.raises(BadArgument, match=text):
        sample_poses(lib, PoseSampleParams(**kwargs), tmp_path / "x.parquet")
    assert not (tmp_path / "x.parquet").exists()


def test_empty_library(tmp_path):
    lib = Library(tmp_path / "empty")
    with lib.lock():
        ensure_layout(lib)
    with pytest.raises(EmptyLibrary, match="no pose sequences"):
        sample_poses(lib, PoseSampleParams(n=10), tmp_path / "x.parquet")


def test_cli_sample_poses_and_errors(lib, tmp_path):
    runner = CliRunner()
    out = tmp_path / "cli.parquet"
    r = runner.invoke(
        app,
        ["sample-poses", "--library", str(lib.root), "--n", "200", "--components", "6", "--out", str(out), "--json"],
    )
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["rows"] == 200 and out.is_file()
    r = runner.invoke(app, ["sample-poses", "--library", str(lib.root), "--n", "0", "--out", str(out)])
    assert r.exit_code == 2
    assert "--n must be a positive integer" in r.stderr
    r = runner.invoke(app, ["sample-poses", "--library", str(tmp_path / "nowhere"), "--out", str(out)])
    assert r.exit_code == 2 and "does not exist" in r.stderr
    r = runner.invoke(app, ["classify-poses", "--library", str(lib.root), "--components", "6", "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout)["components"] == 6


def test_mirrored_rows_keep_the_expression_frames_eyes(lib, tmp_path):
    _, t = _sample(lib, tmp_path, n=800, mirror_prob=0.5)
    frames = np.array([int(s.rsplit(":", 1)[1]) for s in t.column("expression_id").to_pylist()])
    lib_eye = expression_library()["eye_pose"][frames].astype(np.float32)
    lib_jaw = expression_library()["jaw"][frames].astype(np.float32)
    assert np.asarray(t.column("mirrored")).any()
    # The expression is drawn independently of the body: its eyes and jaw are not mirrored with it.
    assert np.array_equal(_arr(t, "eye_pose"), lib_eye)
    assert np.array_equal(_arr(t, "jaw_pose"), lib_jaw)


def test_expression_libraries_of_different_width_are_weighted_by_their_own_shapes(tmp_path):
    from assetkit.ingest import IngestOptions, ingest
    from tests.sampling_fixtures import build_sources

    src = build_sources(tmp_path / "src", expressions=False, n_seq=3)
    (src / "expr").mkdir()
    for name, k in (("narrow", 4), ("wide", 52)):
        np.savez(
            src / "expr" / f"{name}.npz",
            weights=np.full((50, k), 0.5),
            names=np.array([f"{name}{i}" for i in range(k)]),
        )
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [src / "amass", src / "mano", src / "expr"], IngestOptions()).ok
    _, t = _sample(lib, tmp_path, n=4000, components=3)
    ids = np.array([s.split(":")[0] for s in t.column("expression_id").to_pylist()])
    share = (ids == "expr/narrow").mean()
    assert share == pytest.approx(0.5, abs=0.04)  # equal activation, equal frames: equal shares


def test_out_folder_is_a_clear_error(lib, tmp_path):
    with pytest.raises(BadArgument, match="is a folder"):
        sample_poses(lib, PoseSampleParams(n=10), tmp_path)


def test_expression_library_without_blendshapes_does_not_break_sampling(tmp_path):
    from assetkit.ingest import IngestOptions, ingest
    from tests.sampling_fixtures import build_sources

    src = build_sources(tmp_path / "src", n_seq=3)
    np.savez(
        src / "expr" / "eyes_only.npz",
        weights=np.zeros((20, 0)),
        names=np.array([], dtype="<U1"),
        eye_pose=np.full((20, 6), 0.1),
    )
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [src / "amass", src / "mano", src / "expr"], IngestOptions()).ok
    _, t = _sample(lib, tmp_path, n=300, components=3)
    ids = {s.split(":")[0] for s in t.column("expression_id").to_pylist()}
    assert ids == {"expr/faces"}  # zero activation: never drawn with power 1, and no error


@pytest.mark.parametrize(
    "kwargs, text", [({"classify_seed": -1}, "--classify-seed"), ({"classify_subsample": 5}, "--classify-subsample")]
)
def test_classify_options_named_in_errors(lib, tmp_path, kwargs, text):
    with pytest.raises(BadArgument, match=text):
        sample_poses(lib, PoseSampleParams(n=10, **kwargs), tmp_path / "x.parquet")


def test_jsonl_values_round_trip(lib, tmp_path):
    out = tmp_path / "t.jsonl"
    sample_poses(lib, PoseSampleParams(n=40, components=6), out)
    sample_poses(lib, PoseSampleParams(n=40, components=6), tmp_path / "ref.parquet")
    ref = pq.read_table(tmp_path / "ref.parquet")
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert list(rows[0]) == ref.column_names  # the table's column order (what polars and pandas keep)
    for col in ("body_pose", "trans", "expression"):
        got = np.array([r[col] for r in rows], dtype=np.float32)
        assert np.array_equal(got, _arr(ref, col)), col  # shortest decimals round-trip float32 exactly
    assert [r["sequence_id"] for r in rows] == ref.column("sequence_id").to_pylist()
    assert [r["mirrored"] for r in rows] == ref.column("mirrored").to_pylist()
