"""Environment, camera and hair columns of ``assetkit sample``: exact names, reproducibility
(a row regenerates alone, same seed same bytes), per-frame vs per-identity draws, the camera
geometry against hand-computed values, options and config files, and the USD shard prims."""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.errors import BadArgument
from assetkit.interchange.skeleton import REST_POSITIONS
from assetkit.recipes.camera import EXTENT_M, camera_position, draw_camera, joint_positions
from assetkit.recipes.compose import RecipeSampler
from assetkit.recipes.params import RecipeParams
from assetkit.recipes.scene import CameraConfig, SceneConfig
from assetkit.recipes.shards import write_recipes

COLUMNS = [
    "env_id", "env_rotation_deg", "env_exposure_ev", "ground_plane", "camera_focal_mm", "camera_sensor_mm",
    "camera_distance_m", "camera_yaw_deg", "camera_pitch_deg", "camera_roll_deg", "camera_look_at",
    "image_width", "image_height", "hair_scalp", "hair_eyebrows", "hair_eyelashes", "hair_beard",
    "hair_melanin", "hair_redness",
]  # fmt: skip


@pytest.fixture(scope="module")
def table(default_lib):
    return RecipeSampler(default_lib, RecipeParams(n=600, seed=5, frames_per_identity=5)).rows(0, 600)


def test_issue_column_names_present(table):
    assert set(COLUMNS) <= set(table.column_names)
    assert table.column("image_width").to_pylist()[:3] == [256, 256, 256]


def test_rows_regenerate_alone(default_lib, table):
    s = RecipeSampler(default_lib, RecipeParams(n=600, seed=5, frames_per_identity=5))
    assert s.rows(333, 334).equals(table.slice(333, 1))


def test_hair_per_identity_environment_and_camera_per_frame(table):
    d = table.to_pandas()
    by = d.groupby("identity_id")
    for col in ("hair_scalp", "hair_eyebrows", "hair_beard", "hair_melanin", "hair_redness"):
        assert (by[col].nunique(dropna=False) == 1).all(), col
    assert (by["camera_yaw_deg"].nunique() == 5).all() and (by["env_rotation_deg"].nunique() == 5).all()
    assert (d.loc[d.gender != "male", "hair_beard"].isna()).all()  # beards for male identities only by default
    assert d.hair_eyebrows.notna().all() and d.hair_eyelashes.notna().all()
    assert set(d.env_id) == {"indoor_room", "overcast", "sun_sky"}
    assert d.env_rotation_deg.between(0, 360).all()


def test_camera_geometry_by_hand():
    cfg = CameraConfig(
        framing="face",
        focal_mm=(50.0, 50.0),
        fill=(0.5, 0.5),
        yaw_deg=(90.0, 90.0),
        pitch_deg=(30.0, 30.0),
        roll_deg=0.0,
    )
    cam = draw_camera(cfg, np.full((1, 7), 0.5))
    # face extent 0.30 m fills half of a 36 mm square sensor at 50 mm: d = 0.30 * 50 / (0.5 * 36)
    assert cam["distance"][0] == pytest.approx(EXTENT_M["face"] * 50 / (0.5 * 36))
    pos = camera_position(np.zeros((1, 3)), cam["distance"], cam["yaw"], cam["pitch"])[0]
    d = cam["distance"][0]
    assert pos == pytest.approx([d * math.cos(math.radians(30)), d * 0.5, 0.0], abs=1e-9)  # yaw 90°: on +X, 30° up


def test_look_at_follows_the_pose():
    n = 4
    trans = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, -2.0], [0, 0, 0], [0, 0, 0]])
    root = np.zeros((n, 3))
    root[2] = [0, 0, math.pi]  # rolled upside down about +Z: the head goes below the pelvis
    body = np.zeros((n, 63))
    body[3, (12 - 1) * 3] = math.pi / 2  # neck bent 90° about +X: the head moves forward-down
    head = joint_positions(root, body, trans, 15)
    rest = REST_POSITIONS[15]
    assert head[0] == pytest.approx(rest) and head[1] == pytest.approx(rest + trans[1])
    pelvis = REST_POSITIONS[0]
    assert head[2] == pytest.approx(pelvis + np.array([-1, -1, 1]) * (rest - pelvis))
    neck = REST_POSITIONS[12]
    off = rest - neck
    assert head[3] == pytest.approx(neck + np.array([off[0], -off[2], off[1]]))


def test_same_seed_same_bytes_and_manifest_records_scene(default_lib, tmp_path):
    cfg = tmp_path / "scene.toml"
    cfg.write_text(
        '[environment]\nindoor_share = 1.0\n[camera]\nframing = "hands"\nimage_width = 320\n[hair]\nscalp_none = 1.0\n'
    )
    args = [
        "sample",
        "--n",
        "40",
        "--seed",
        "9",
        "--frames-per-identity",
        "4",
        "--scene-config",
        str(cfg),
        "--image-height",
        "240",
    ]
    r1 = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "a")])
    r2 = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "b")])
    assert r1.exit_code == 0 and r2.exit_code == 0, r1.output + r2.output
    a, b = (tmp_path / "a" / "shard-00000-of-00001.parquet"), (tmp_path / "b" / "shard-00000-of-00001.parquet")
    assert a.read_bytes() == b.read_bytes()
    t = pq.read_table(a).to_pandas()
    assert set(t.env_id) == {"indoor_room"} and t.hair_scalp.isna().all()
    assert set(t.image_width) == {320} and set(t.image_height) == {240}
    m = json.loads((tmp_path / "a" / "manifest.json").read_text())
    scene = m["parameters"]["scene"]
    assert scene["camera"]["framing"] == "hands" and scene["camera"]["focal_mm"] == [50.0, 100.0]
    assert scene["environment"]["indoor_share"] == 1.0 and m["metadata"]["scene"]["environments"]


def test_bad_scene_config_messages(tmp_path):
    bad = tmp_path / "bad.json"
    for text, msg in (
        ('{"lights": {}}', "unknown section"),
        ('{"camera": {"zoom": 2}}', "unknown key"),
        ('{"camera": {"framing": "feet"}}', "framing must be one of body, face, hands"),
        ('{"environment": {"indoor_share": 2}}', "indoor_share must be a number in"),
        ('{"camera": {"pitch_deg": [40, 10]}}', "pitch_deg must be"),
        ("{nope", "not valid JSON"),
    ):
        bad.write_text(text)
        with pytest.raises(BadArgument, match=msg):
            SceneConfig.from_file(bad)


def test_no_scene_drops_the_columns(default_lib):
    t = RecipeSampler(default_lib, RecipeParams(n=10, scene_columns=False)).rows(0, 10)
    assert not set(COLUMNS) & set(t.column_names)


def test_usd_shard_has_dome_camera_ground_and_hair(default_lib, tmp_path):
    from pxr import Usd, UsdGeom, UsdLux

    r = write_recipes(default_lib, RecipeParams(n=4, seed=2, frames_per_identity=2), tmp_path / "u", usd=True)
    shard = r.manifest["shards"][0]
    t = pq.read_table(tmp_path / "u" / shard["file"]).to_pandas()
    stage = Usd.Stage.Open(str(tmp_path / "u" / shard["usd"]["file"]))
    for i, row in enumerate(stage.GetPrimAtPath("/Recipes").GetChildren()):
        dome = UsdLux.DomeLight(row.GetChild("Environment"))
        assert dome and dome.GetTextureFormatAttr().Get() == "latlong"
        assert dome.GetExposureAttr().Get() == pytest.approx(t.env_exposure_ev[i])
        cam = UsdGeom.Camera(row.GetChild("Camera"))
        assert cam.GetFocalLengthAttr().Get() == pytest.approx(t.camera_focal_mm[i])
        m = np.array(UsdGeom.Xformable(cam).ComputeLocalToWorldTransform(0))
        to_target = np.array(t.camera_look_at[i]) - m[3, :3]
        assert np.linalg.norm(to_target) == pytest.approx(t.camera_distance_m[i], rel=1e-5)
        assert (-m[2, :3]) @ to_target / np.linalg.norm(to_target) == pytest.approx(1.0, abs=1e-6)  # aims at it
        assert row.GetChild("Ground").IsValid() == bool(t.ground_plane[i])
        brows = "Eyebrows_" + t.hair_eyebrows[i].split("/")[1]  # named from the asset id (Blender shows it)
        assert row.GetChild("Hair").GetChild(brows).GetAttribute("assetkit:parentJoint").Get() == "head"
