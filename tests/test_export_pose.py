"""export-pose: one pose/recipe row as a .smpl file (smplcodec) or a UsdSkel animation."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.errors import (
    BadArgument,
    BadManifest,
    MissingKey,
    NonFiniteValues,
    UnknownGender,
    UnreadableFile,
)
from assetkit.interchange import export_pose, read_pose_row
from assetkit.interchange import skeleton as S
from assetkit.poses.rotations import axis_angle_to_matrix, axis_angle_to_quaternion, quaternion_to_axis_angle
from assetkit.poses.sample import pose_table_schema
from assetkit.schema import TABLE_SCHEMA_VERSIONS
from assetkit.tables import TableWriter, table_metadata, write_table
from assetkit.usd import validate_usd

POSE_COLS = {
    "root_orient": 3,
    "body_pose": 63,
    "left_hand_pose": 45,
    "right_hand_pose": 45,
    "eye_pose": 6,
    "jaw_pose": 3,
    "trans": 3,
}
N_EXPR = 4


def pose_values(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Known float32 pose columns; joint angles below pi so axis-angles come back unchanged."""
    rng = np.random.default_rng(seed)
    out = {}
    for name, width in POSE_COLS.items():
        v = rng.uniform(-1.5, 1.5, (n, width)) if name == "trans" else rng.uniform(-0.9, 0.9, (n, width))
        out[name] = v.astype(np.float32)
    out["expression"] = rng.uniform(0, 1, (n, N_EXPR)).astype(np.float32)
    return out


def _fixed(a: np.ndarray) -> pa.Array:
    return pa.FixedSizeListArray.from_arrays(pa.array(np.ascontiguousarray(a).reshape(-1)), a.shape[1])


def pose_table(values: dict, genders: list[str]) -> pa.Table:
    """A table with :func:`pose_table_schema`'s columns (non-pose columns filled plainly)."""
    schema = pose_table_schema(N_EXPR)
    n = len(genders)
    cols = {}
    for field in schema:
        if field.name in values:
            cols[field.name] = _fixed(values[field.name])
        elif field.name == "gender":
            cols[field.name] = pa.array(genders)
        elif pa.types.is_string(field.type):
            cols[field.name] = pa.array(["x"] * n)
        elif pa.types.is_boolean(field.type):
            cols[field.name] = pa.array([False] * n)
        else:
            cols[field.name] = pa.array(np.zeros(n)).cast(field.type)
    return pa.Table.from_pydict(cols, schema=schema)


def meta(table: str = "poses", **extra) -> dict:
    return table_metadata(
        table=table,
        schema_version=TABLE_SCHEMA_VERSIONS[table],
        parameters={},
        seed=0,
        library_content_hash="sha256:0",
        extra={"expression_names": [f"shape{i}" for i in range(N_EXPR)], **extra},
    )


@pytest.fixture()
def poses(tmp_path):
    values = pose_values(6)
    genders = ["female", "male", "neutral", "female", "male", "neutral"]
    path = write_table(tmp_path / "poses.parquet", pose_table(values, genders), meta())
    return path, values, genders


def recipe_meta(stored_fps) -> dict:
    """Recipe shards record the pose sampler's metadata under ``pose``."""
    return table_metadata(
        table="recipes",
        schema_version=TABLE_SCHEMA_VERSIONS["recipes"],
        parameters={},
        seed=0,
        library_content_hash="sha256:0",
        extra={"pose": {"expression_names": [f"e{i}" for i in range(N_EXPR)], "stored_fps": stored_fps}},
    )


def recipe_table(values: dict, genders: list[str], betas: np.ndarray) -> pa.Table:
    cols = {f"pose_{k}": _fixed(v) for k, v in values.items()}
    cols["gender"] = pa.array(genders)  # the identity's gender, not the motion subject's pose_gender
    cols["pose_gender"] = pa.array(["female"] * len(genders))
    cols["body_betas"] = _fixed(betas)
    cols["identity_id"] = pa.array([f"id{i}" for i in range(len(genders))])
    return pa.table(cols)


def manifest_of(shards, **kw) -> dict:
    return {"table": "recipes", "schema_version": 1, "shards": shards, "parameters": {}, **kw}


def write_recipe_folder(folder, values, genders, betas, cuts=(0, 4, 7, 10), stored_fps=(60.0,)):
    """Shards of rows [cuts[i], cuts[i+1]) and a manifest as ``assetkit sample --shards`` writes it."""
    folder.mkdir()
    shards = []
    for i in range(len(cuts) - 1):
        sl = slice(cuts[i], cuts[i + 1])
        name = f"recipes-{i:05d}.parquet"
        part = recipe_table({k: v[sl] for k, v in values.items()}, genders[sl], betas[sl])
        write_table(folder / name, part, recipe_meta(list(stored_fps)))
        shards.append({"file": name, "rows": [cuts[i], cuts[i + 1]], "sha256": "sha256:0"})
    (folder / "manifest.json").write_text(json.dumps(manifest_of(shards)))
    return folder


def expected_smplh(values: dict, i: int) -> np.ndarray:
    return np.concatenate(
        [values["root_orient"][i], values["body_pose"][i], values["left_hand_pose"][i], values["right_hand_pose"][i]]
    ).reshape(52, 3)


# --- .smpl ------------------------------------------------------------------------------
def test_smpl_round_trip_gives_the_same_values(poses, tmp_path):
    from smplcodec import SMPLCodec, SMPLGender, SMPLVersion

    path, values, genders = poses
    result = export_pose(path, 3, "smpl", tmp_path / "out" / "row3.smpl")
    codec = SMPLCodec.from_file(result.path)
    assert codec.smpl_version == SMPLVersion.SMPLH and codec.gender == SMPLGender.FEMALE
    assert codec.frame_count == 1 and isinstance(codec.frame_rate, float) and codec.frame_rate == 30.0
    assert codec.body_pose.shape == (1, 22, 3) and codec.left_hand_pose.shape == (1, 15, 3)
    np.testing.assert_array_equal(codec.body_pose[0, 0], values["root_orient"][3])
    np.testing.assert_array_equal(codec.body_pose[0, 1:].reshape(-1), values["body_pose"][3])
    np.testing.assert_array_equal(codec.left_hand_pose.reshape(-1), values["left_hand_pose"][3])
    np.testing.assert_array_equal(codec.right_hand_pose.reshape(-1), values["right_hand_pose"][3])
    np.testing.assert_array_equal(codec.body_translation.reshape(-1), values["trans"][3])
    np.testing.assert_array_equal(codec.full_pose[0], expected_smplh(values, 3))
    assert codec.shape_parameters is None  # pose tables carry no betas
    assert not list((tmp_path / "out").glob(".tmp-*"))


def test_smpl_from_sharded_recipes_uses_global_row_and_betas(tmp_path):
    from smplcodec import SMPLCodec, SMPLGender

    values = pose_values(10, seed=1)
    genders = ["male", "female", "neutral", "male", "female", "male", "neutral", "female", "male", "female"]
    betas = np.random.default_rng(2).normal(0, 1, (10, 16)).astype(np.float32)
    folder = write_recipe_folder(tmp_path / "recipes", values, genders, betas)
    for row in (0, 3, 4, 8, 9):
        result = export_pose(folder, row, "smpl", tmp_path / f"r{row}.smpl")
        assert result.kind == "recipes" and result.source.name == f"recipes-{(row >= 4) + (row >= 7):05d}.parquet"
        codec = SMPLCodec.from_file(result.path)
        # Neutral-space betas go with the neutral model, whatever the identity's gender.
        assert codec.gender == SMPLGender.NEUTRAL and codec.frame_rate == 60.0
        np.testing.assert_array_equal(codec.full_pose[0], expected_smplh(values, row))
        np.testing.assert_array_equal(codec.shape_parameters, betas[row])
    # The manifest file itself and a single shard work as TABLE too.
    assert export_pose(folder / "manifest.json", 5, "smpl", tmp_path / "m.smpl").row_in_file == 1
    single = read_pose_row(folder / "recipes-00001.parquet", 1)
    assert single.row == 1 and single.expression_names == ("e0", "e1", "e2", "e3")
    with pytest.raises(BadArgument, match=r"rows 0\.\.9"):
        read_pose_row(folder, 10)


def test_frame_rate_from_metadata_and_row_in_a_later_row_group(tmp_path):
    values = pose_values(7)
    table = pose_table(values, ["male"] * 7)
    path = tmp_path / "small_groups.parquet"
    with TableWriter(path, table.schema, row_group_size=2) as w:
        w.write(table)
        w.finish(meta(frame_rate=60))
    import pyarrow.parquet as pq

    assert pq.ParquetFile(path).metadata.num_row_groups == 4
    row = read_pose_row(path, 5)
    assert row.frame_rate == 60.0 and row.expression_names == tuple(f"shape{i}" for i in range(N_EXPR))
    np.testing.assert_array_equal(row.smplh_pose(), expected_smplh(values, 5))
    np.testing.assert_array_equal(row.expression, values["expression"][5])


def test_several_stored_rates_give_the_default_rate(tmp_path):
    values = pose_values(2)
    folder = write_recipe_folder(
        tmp_path / "r", values, ["male", "female"], np.zeros((2, 10), np.float32), cuts=(0, 2), stored_fps=(30.0, 50.0)
    )
    assert read_pose_row(folder, 1).frame_rate == 30.0


@pytest.mark.parametrize("suffix", ["jsonl", "csv"])
def test_text_tables(tmp_path, suffix):
    values = pose_values(3)
    path = write_table(tmp_path / f"poses.{suffix}", pose_table(values, ["female", "male", "female"]), meta())
    row = read_pose_row(path, 1)
    assert row.gender == "male"
    np.testing.assert_allclose(row.smplh_pose(), expected_smplh(values, 1), rtol=1e-6)
    np.testing.assert_allclose(row.trans, values["trans"][1], rtol=1e-6)
    with pytest.raises(BadArgument, match="has 3 rows"):
        read_pose_row(path, 3)


@pytest.fixture(scope="module")
def sampled(tmp_path_factory):
    """A real ``sample-poses`` table of a small ingested library."""
    from assetkit.poses.sample import PoseSampleParams, sample_poses
    from tests.sampling_fixtures import build_library

    tmp = tmp_path_factory.mktemp("export_sampled")
    lib = build_library(tmp)
    sample_poses(lib, PoseSampleParams(n=40, seed=3, components=2), tmp / "poses.parquet")
    return tmp / "poses.parquet"


def test_real_sampled_table_exports_both_formats(sampled, tmp_path):
    import pyarrow.parquet as pq
    from smplcodec import SMPLCodec

    table = pq.read_table(sampled)
    i = 17

    def col(name):
        return np.asarray(table.column(name)[i].as_py(), dtype=np.float32)

    expected = np.concatenate(
        [col("root_orient"), col("body_pose"), col("left_hand_pose"), col("right_hand_pose")]
    ).reshape(52, 3)
    codec = SMPLCodec.from_file(export_pose(sampled, i, "smpl", tmp_path / "a.smpl").path)
    np.testing.assert_array_equal(codec.full_pose[0], expected)
    np.testing.assert_array_equal(codec.body_translation[0], col("trans"))
    assert codec.frame_rate == 30.0
    out = export_pose(sampled, i, "usd", tmp_path / "a.usda").path
    assert [f for f in validate_usd(out) if f.severity == "error"] == []
    _, anim = _open_anim(out)
    quats = np.array([[q.GetReal(), *q.GetImaginary()] for q in anim.GetRotationsAttr().Get(0)])
    # Sampled angles may exceed pi: compare rotations, not axis-angle vectors.
    np.testing.assert_allclose(
        axis_angle_to_matrix(quaternion_to_axis_angle(quats)), axis_angle_to_matrix(expected), atol=1e-5
    )


# --- USD --------------------------------------------------------------------------------
def _open_anim(path):
    from pxr import Usd, UsdSkel

    stage = Usd.Stage.Open(str(path))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Human/Animation"))
    return stage, anim


@pytest.mark.parametrize("eyes", [False, True])
def test_usd_animation_reproduces_the_row_and_validates(poses, tmp_path, eyes):
    from pxr import Gf, UsdGeom, UsdSkel

    path, values, _ = poses
    out = export_pose(path, 2, "usd", tmp_path / "row2.usda", eyes=eyes).path
    errors = [f for f in validate_usd(out) if f.severity == "error"]
    assert errors == []
    stage, anim = _open_anim(out)
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0 and UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert stage.GetDefaultPrim().GetPath() == "/Human" and stage.GetDefaultPrim().IsA(UsdSkel.Root)
    n = 54 if eyes else 52
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/Human/Skeleton"))
    joints = list(skel.GetJointsAttr().Get())
    assert len(joints) == n and joints[0] == "pelvis" and joints[20].endswith("left_elbow/left_wrist")
    assert joints[22] == joints[20] + "/left_index1" and joints[51].endswith("right_thumb2/right_thumb3")
    assert list(anim.GetJointsAttr().Get()) == joints
    assert anim.GetRotationsAttr().GetTimeSamples() == [0.0]

    quats = np.array([[q.GetReal(), *q.GetImaginary()] for q in anim.GetRotationsAttr().Get(0)])
    expected = expected_smplh(values, 2)
    if eyes:
        expected = np.concatenate([expected, values["eye_pose"][2].reshape(2, 3)])
    np.testing.assert_allclose(quaternion_to_axis_angle(quats), expected, atol=2e-6)
    # Same rotation as Rodrigues' matrix (Gf is row-vector: its matrix is the transpose).
    for j in (0, 7, 30):
        g = np.array(Gf.Matrix3d(Gf.Rotation(Gf.Quatd(*quats[j]))))
        np.testing.assert_allclose(g.T, axis_angle_to_matrix(expected[j]), atol=2e-6)

    trans = np.array(anim.GetTranslationsAttr().Get(0))
    np.testing.assert_allclose(trans[0] - S.REST_POSITIONS[0], values["trans"][2], atol=1e-6)
    np.testing.assert_allclose(trans[1:], S.rest_local_offsets(eyes)[1:], atol=1e-7)
    prim = anim.GetPrim()
    np.testing.assert_array_equal(np.array(prim.GetAttribute("assetkit:rootTranslation").Get()), values["trans"][2])
    np.testing.assert_array_equal(np.array(prim.GetAttribute("assetkit:jawPose").Get()), values["jaw_pose"][2])
    assert prim.GetAttribute("assetkit:gender").Get() == "neutral"
    assert list(anim.GetBlendShapesAttr().Get()) == [f"shape{i}" for i in range(N_EXPR)]
    np.testing.assert_allclose(anim.GetBlendShapeWeightsAttr().Get(0), values["expression"][2])


def test_usd_binary_suffix_and_bad_suffix(poses, tmp_path):
    path, values, _ = poses
    out = export_pose(path, 0, "usd", tmp_path / "row0.usdc").path
    assert out.read_bytes()[:8] == b"PXR-USDC"
    _, anim = _open_anim(out)
    assert len(anim.GetRotationsAttr().Get(0)) == 52
    with pytest.raises(BadArgument, match="usda"):
        export_pose(path, 0, "usd", tmp_path / "row0.fbx")


def test_rest_skeleton_is_consistent():
    paths = S.joint_paths(eyes=True)
    assert len(paths) == 54 and len(set(paths)) == 54
    for j, parent in enumerate(S.PARENTS):
        assert parent < j
        if parent >= 0:
            assert paths[j] == f"{paths[parent]}/{paths[j].rsplit('/', 1)[-1]}"
    assert S.PARENTS[22:25] == (20, 22, 23) and S.PARENTS[37] == 21 and S.PARENTS[49:52] == (21, 49, 50)
    # Left/right symmetric, fingers of the left hand to +x of the left wrist.
    pos = S.REST_POSITIONS
    np.testing.assert_allclose(pos[37:52] * [-1, 1, 1], pos[22:37])
    assert (pos[22:37, 0] > pos[20, 0]).all()


# --- rotations --------------------------------------------------------------------------
def test_axis_angle_to_quaternion_reference_values_shapes_and_nan():
    q = axis_angle_to_quaternion([0.0, 0.0, np.pi / 2])
    np.testing.assert_allclose(q, [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-15)
    np.testing.assert_allclose(axis_angle_to_quaternion([np.pi, 0, 0]), [0, 1, 0, 0], atol=1e-15)
    np.testing.assert_array_equal(axis_angle_to_quaternion(np.zeros(3)), [1, 0, 0, 0])
    aa = np.random.default_rng(0).normal(0, 1, (4, 5, 3))
    q = axis_angle_to_quaternion(aa)
    assert q.shape == (4, 5, 4)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0)
    np.testing.assert_allclose(quaternion_to_axis_angle(q), aa, atol=1e-12)
    with np.errstate(invalid="ignore"):
        assert np.isnan(axis_angle_to_quaternion([np.nan, 0, 0])).all()
        assert np.isnan(quaternion_to_axis_angle([np.inf, 0, 0, 0])).all()
        assert np.isnan(quaternion_to_axis_angle([np.nan, 0, 0, 0])).all()


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-3.6, 3.6), min_size=3, max_size=3))
def test_quaternion_round_trip_property(v):
    aa = np.array(v)
    back = quaternion_to_axis_angle(axis_angle_to_quaternion(aa))
    np.testing.assert_allclose(back, aa, atol=1e-9)  # norms stay below 2 pi here


# --- errors -----------------------------------------------------------------------------
def test_bad_rows(poses):
    path, _, _ = poses
    with pytest.raises(BadArgument, match=r"row 6 is out of range: the table has 6 rows \(0\.\.5\)") as exc:
        read_pose_row(path, 6)
    assert exc.value.path == str(path)
    with pytest.raises(BadArgument, match=">= 0"):
        read_pose_row(path, -1)


def test_missing_file_and_unreadable_table(tmp_path):
    with pytest.raises(UnreadableFile, match="does not exist"):
        read_pose_row(tmp_path / "none.parquet", 0)
    junk = tmp_path / "junk.parquet"
    junk.write_bytes(b"not parquet at all")
    with pytest.raises(UnreadableFile, match="not a readable Parquet") as exc:
        read_pose_row(junk, 0)
    assert exc.value.path == str(junk)
    with pytest.raises(UnreadableFile, match="manifest.json"):
        read_pose_row(tmp_path, 0)


@pytest.mark.parametrize("suffix", ["parquet", "csv"])
def test_table_kind_and_schema_version_are_checked(tmp_path, suffix):
    import pyarrow.parquet as pq

    from assetkit.errors import SchemaVersionError

    values = pose_values(2)
    table = pose_table(values, ["female", "male"])
    newer = write_table(tmp_path / f"newer.{suffix}", table, {**meta(), "schema_version": 99})
    with pytest.raises(SchemaVersionError, match=r"schema version 99; this assetkit reads \[1, 2, 3\]"):
        read_pose_row(newer, 0)
    other = write_table(tmp_path / f"other.{suffix}", table, meta(table="identities"))
    with pytest.raises(UnreadableFile, match="'identities' table, not a pose or recipe table"):
        read_pose_row(other, 0)
    bare = tmp_path / "bare.parquet"
    pq.write_table(table, bare)  # the same columns, without assetkit's metadata
    with pytest.raises(SchemaVersionError, match="no assetkit metadata"):
        read_pose_row(bare, 0)


def test_missing_columns(tmp_path):
    values = pose_values(2)
    table = pose_table(values, ["male", "male"]).drop_columns(["body_pose", "trans"])
    path = write_table(tmp_path / "partial.parquet", table, meta())
    with pytest.raises(MissingKey, match="body_pose, trans"):
        read_pose_row(path, 0)


def test_bad_values(tmp_path):
    values = pose_values(2)
    values["trans"][1, 0] = np.nan
    path = write_table(tmp_path / "v.parquet", pose_table(values, ["robot", "male"]), meta())
    with pytest.raises(UnknownGender, match="robot"):
        read_pose_row(path, 0)
    with pytest.raises(NonFiniteValues, match="trans"):
        read_pose_row(path, 1)


def test_bad_manifest(tmp_path):
    folder = tmp_path / "r"
    folder.mkdir()
    manifest = folder / "manifest.json"
    manifest.write_text("{")
    with pytest.raises(UnreadableFile, match="unreadable"):
        read_pose_row(folder, 0)
    manifest.write_text(json.dumps({**manifest_of([]), "table": "poses"}))
    with pytest.raises(UnreadableFile, match="not 'recipes'"):
        read_pose_row(folder, 0)
    manifest.write_text(json.dumps(manifest_of([{"file": "a.parquet", "rows": [3, 1]}])))
    with pytest.raises(BadManifest, match="shard 0"):
        read_pose_row(folder, 0)
    manifest.write_text(json.dumps(manifest_of([{"file": "a.parquet", "rows": [0, 5]}])))
    with pytest.raises(UnreadableFile, match="does not exist"):
        read_pose_row(manifest, 2)
    manifest.write_text(json.dumps({"table": "recipes", "schema_version": 1, "rows": 5}))
    with pytest.raises(MissingKey, match="shards"):
        read_pose_row(folder, 0)


def test_bad_format_and_eyes_with_smpl(poses, tmp_path):
    path, _, _ = poses
    with pytest.raises(BadArgument, match="smpl, usd"):
        export_pose(path, 0, "fbx", tmp_path / "x.fbx")
    with pytest.raises(BadArgument, match="eye"):
        export_pose(path, 0, "smpl", tmp_path / "x.smpl", eyes=True)


# --- CLI --------------------------------------------------------------------------------
def test_cli_exports_and_reports(poses, tmp_path):
    path, _, _ = poses
    runner = CliRunner()
    out = tmp_path / "cli.usda"
    res = runner.invoke(
        app, ["export-pose", str(path), "--row", "4", "--format", "usd", "--out", str(out), "--validate", "--json"]
    )
    assert res.exit_code == 0, res.stderr
    report = json.loads(res.stdout)
    assert report["path"] == str(out) and report["row"] == 4 and report["validation_errors"] == 0
    assert out.is_file() and res.stderr == ""
    res = runner.invoke(
        app, ["export-pose", str(path), "--row", "1", "--format", "smpl", "--out", str(tmp_path / "cli.smpl")]
    )
    assert res.exit_code == 0 and "wrote row 1" in res.stdout and (tmp_path / "cli.smpl").is_file()


def test_cli_errors_exit_2_with_the_file_on_stderr(poses, tmp_path):
    path, _, _ = poses
    runner = CliRunner()
    res = runner.invoke(
        app, ["export-pose", str(path), "--row", "99", "--format", "smpl", "--out", str(tmp_path / "x.smpl")]
    )
    assert res.exit_code == 2 and res.stdout == ""
    assert res.stderr.startswith(f"error: {path}: row 99 is out of range")
    assert not (tmp_path / "x.smpl").exists()
    res = runner.invoke(app, ["export-pose", str(tmp_path / "gone.parquet"), "--row", "0", "--format", "usd"])
    assert res.exit_code == 2 and "gone.parquet: table does not exist" in res.stderr
    res = runner.invoke(app, ["export-pose", str(path), "--row", "0", "--format", "obj"])
    assert res.exit_code == 2 and "'obj' is not one of 'smpl', 'usd'" in res.stderr


def test_cli_help():
    res = CliRunner().invoke(app, ["export-pose", "--help"])
    assert res.exit_code == 0 and "UsdSkel" in res.stdout and "--row" in res.stdout
