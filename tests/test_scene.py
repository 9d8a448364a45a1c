"""Recipe rows as USD scenes: validation, the skinning convention, fallbacks, compositing, errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from assetkit.errors import AssetkitError, BadArgument
from assetkit.recipes.params import RecipeParams
from assetkit.recipes.shards import write_recipes
from assetkit.scene import build_scenes, head_faces, parse_rows
from assetkit.scene.body import load_body_model
from assetkit.scene.rows import DEFAULTS, camera_placement, settings_of
from assetkit.scene.skin import Garment, composite


@pytest.fixture(scope="module")
def recipes(default_lib, tmp_path_factory):
    out = tmp_path_factory.mktemp("scene-recipes") / "r"
    write_recipes(default_lib, RecipeParams(n=4, seed=3), out)
    return out


@pytest.fixture(scope="module")
def scenes(default_lib, recipes, tmp_path_factory):
    out = tmp_path_factory.mktemp("scenes")
    return out, build_scenes(default_lib, recipes, (0, 2), out)


@pytest.fixture(scope="module")
def bare_recipes(default_lib, tmp_path_factory):
    """Recipes without the environment, camera and hair columns (``--no-scene``)."""
    out = tmp_path_factory.mktemp("bare-recipes") / "r"
    write_recipes(default_lib, RecipeParams(n=2, seed=3, scene_columns=False), out)
    return out


def test_scenes_validate_clean_and_use_the_rows_scene(recipes, scenes):
    from pxr import Usd, UsdGeom

    out, results = scenes
    assert [r.row for r in results] == [0, 1]
    table = pq.read_table(next(recipes.glob("*.parquet"))).to_pylist()
    for r, rec in zip(results, table, strict=False):
        assert r.validation_errors == [] and r.validation_warnings == [], r.validation_errors + r.validation_warnings
        assert r.defaulted == () and r.environment == rec["env_id"]
        assert (out / f"row_{r.row:09d}" / "body_albedo.png").is_file()
        assert r.segmentation[1] == "/Scene/Human/Body"
        assert set(r.hair) == {rec[f"hair_{k}"] for k in ("scalp", "eyebrows", "eyelashes", "beard")} - {None}
        stage = Usd.Stage.Open(r.path)
        cam = UsdGeom.Camera(stage.GetPrimAtPath("/Scene/Camera"))
        m = np.array(UsdGeom.Xformable(cam).ComputeLocalToWorldTransform(0))
        eye, view = m[3, :3], -m[2, :3]  # row-vector matrices: row 3 translation, row 2 the camera's +Z
        look = np.asarray(rec["camera_look_at"], dtype=np.float64)
        np.testing.assert_allclose(np.linalg.norm(eye - look), rec["camera_distance_m"], rtol=1e-5)
        np.testing.assert_allclose(view, (look - eye) / np.linalg.norm(look - eye), atol=1e-5)
        assert cam.GetFocalLengthAttr().Get() == pytest.approx(rec["camera_focal_mm"])
        dome = stage.GetPrimAtPath("/Scene/Environment")
        assert dome.GetAttribute("inputs:exposure").Get() == pytest.approx(rec["env_exposure_ev"])
        assert dome.GetAttribute("inputs:texture:file").Get() is not None  # the catalog's map, composed
        assert (stage.GetPrimAtPath("/Scene/Ground").IsValid()) == bool(rec["ground_plane"])
        meta = dict(stage.GetRootLayer().customLayerData)["assetkit"]
        assert meta["domain"] == "scene" and list(meta["defaulted"]) == []


def test_tables_without_scene_columns_fall_back_visibly(default_lib, bare_recipes, tmp_path):
    results = build_scenes(default_lib, bare_recipes, (0, 1), tmp_path / "a")
    build_scenes(default_lib, bare_recipes, (0, 1), tmp_path / "b", validate=False)
    for rel in ("row_000000000.usdc", "environments/sky.exr"):
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel
    r = results[0]
    assert r.validation_errors == [] and r.validation_warnings == [], r.validation_errors + r.validation_warnings
    assert set(r.defaulted) == set(DEFAULTS) and r.environment == "builtin:sky" and r.hair == ()
    assert (tmp_path / "a" / "environments" / "sky.exr").is_file()


def test_usdskel_skinning_equals_smpl_lbs(default_lib, recipes, scenes):
    """pxr's own skinning of the scene reproduces SMPL's LBS of the row (the model's weights)."""
    import shutil

    from pxr import Usd, UsdGeom, UsdSkel

    out, results = scenes
    baked = out / "baked.usdc"
    shutil.copy(results[0].path, baked)
    stage = Usd.Stage.Open(str(baked))
    UsdSkel.BakeSkinning(stage.Traverse())
    got = np.array(UsdGeom.Mesh(stage.GetPrimAtPath("/Scene/Human/Body")).GetPointsAttr().Get(0))
    rest = np.array(UsdGeom.Mesh(stage.GetPrimAtPath("/Scene/Human/Body")).GetPointsAttr().Get())
    model = load_body_model(default_lib.root / "sources/identity/smplh_neutral.npz")
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Scene/Human/Animation"))
    quats = np.array([[q.GetReal(), *q.GetImaginary()] for q in anim.GetRotationsAttr().Get(0)])
    angle = 2 * np.arccos(np.clip(quats[:, 0], -1, 1))
    axis = quats[:, 1:] / np.maximum(np.linalg.norm(quats[:, 1:], axis=1, keepdims=True), 1e-12)
    pose = axis * angle[:, None]
    betas = pq.read_table(next(recipes.glob("*.parquet"))).column("body_betas")[0].as_py()
    joints = model.rest_joints(model.shaped(np.asarray(betas)))
    trans = np.array(anim.GetTranslationsAttr().Get(0)[0]) - joints[0]
    expected = model.pose_vertices(rest, joints, model.world_transforms(joints, pose, trans))
    # 4 influences per vertex in the scene vs all of the model's: the synthetic body has <= 4.
    np.testing.assert_allclose(got, expected, atol=1e-4)


def test_head_faces_are_the_head(default_lib):
    model = load_body_model(default_lib.root / "sources/identity/smplh_neutral.npz")
    heads = head_faces(model)
    y = model.template[model.faces].mean(axis=1)[:, 1]
    rel = (y - y.min()) / np.ptp(y)  # 0 at the feet, 1 at the crown
    assert heads.any() and rel[heads].min() > 0.86 and rel[~heads].max() < rel[heads].min() + 0.05


def test_missing_and_null_columns(recipes):
    cols = set(DEFAULTS) - {"image_width"}
    record = {**DEFAULTS, "env_id": "builtin:sun", "camera_look_at": [0.0, 1.0, 0.0], "camera_distance_m": 3.0}
    s = settings_of(record, cols, 0)
    assert s.defaulted == ("image_width",) and s.env_id == "builtin:sun" and s.camera_look_at == (0.0, 1.0, 0.0)
    with pytest.raises(BadArgument, match="row 7: column 'camera_distance_m' is null"):
        settings_of({**record, "camera_distance_m": None}, cols, 7)
    with pytest.raises(BadArgument, match="camera_focal_mm must be > 0"):
        settings_of({**record, "camera_focal_mm": 0}, cols, 1)


def test_fallback_camera_frames_the_body():
    fixed = {"camera_distance_m": 4.0, "camera_look_at": None, "camera_yaw_deg": 90.0, "camera_pitch_deg": 0.0}
    s = settings_of({**DEFAULTS, **fixed}, set(DEFAULTS) - {"camera_look_at"}, 0)
    eye, target = camera_placement(s, np.array([[-1.0, 0.0, -1.0], [1.0, 2.0, 1.0]]))
    np.testing.assert_allclose(eye, [4.0, 1.0, 0.0], atol=1e-12)  # yaw 90: on +x, at the box centre's height
    auto = settings_of({**DEFAULTS, "camera_look_at": [0.0, 1.0, 0.0], "camera_distance_m": 1.0}, set(DEFAULTS), 0)
    auto = dataclasses.replace(auto, camera_distance_m=None)
    eye, _ = camera_placement(auto, np.array([[-0.2, 0.0, -0.2], [0.2, 1.8, 0.2]]))
    radius = 0.5 * np.linalg.norm([0.4, 1.8, 0.4])
    half_fov = np.arctan(0.5 * 36.0 / 50.0)
    assert np.linalg.norm(eye - [0.0, 1.0, 0.0]) == pytest.approx(1.1 * radius / np.sin(half_fov))


def test_composite_layers_garments_over_skin(tmp_path):
    import OpenImageIO as oiio

    def write(name, px, fmt="uint8"):
        path = tmp_path / name
        o = oiio.ImageOutput.create(str(path))
        o.open(str(path), oiio.ImageSpec(px.shape[1], px.shape[0], px.shape[2], fmt))
        o.write_image(np.ascontiguousarray(px))
        o.close()
        return path

    h = w = 64

    def garment(asset_id, rgb, covered, layer, scale):
        """A garment of one colour whose displacement is off the midlevel on ``covered`` texels."""
        disp = np.full((h, w, 1), 32768, np.uint16)
        disp[covered] = {1: 40000, 2: 50000}[layer]
        stem = asset_id.replace("/", "_")
        maps = {
            "albedo": write(f"{stem}_albedo.png", np.full((h, w, 3), rgb, np.uint8)),
            "displacement": write(f"{stem}_disp.png", disp, "uint16"),
        }
        return Garment(asset_id, maps, layer=layer, displacement_scale=scale, displacement_midlevel=0.5)

    under = garment("top/a", (255, 0, 0), np.s_[:32], 1, 0.01)  # the top half
    over = garment("top/b", (0, 0, 255), np.s_[:, :32], 2, 0.02)  # the left half
    skin = np.full((h, w, 3), 0.3, np.float32)
    surf = composite(skin, None, [over, under])  # order given does not matter: layers decide
    assert surf.garments == ("top/a", "top/b")
    np.testing.assert_allclose(surf.albedo[0, 0], [0, 0, 1], atol=1e-6)  # both: the higher layer
    np.testing.assert_allclose(surf.albedo[0, 63], [1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(surf.albedo[63, 63], [0.3, 0.3, 0.3], atol=1e-6)
    assert surf.displacement[63, 63] == 0.0
    np.testing.assert_allclose(surf.displacement[0, 63], (40000 / 65535 - 0.5) * 0.01, rtol=1e-4)
    np.testing.assert_allclose(surf.displacement[0, 0], (50000 / 65535 - 0.5) * 0.02, rtol=1e-4)


def test_identity_adjustment_keeps_the_skin(default_lib, recipes):
    from assetkit.scene.skin import adjusted_skin
    from assetkit.textures.skintone import linear_to_lab

    row = pq.read_table(next(recipes.glob("*.parquet"))).slice(0, 1).to_pylist()[0]
    path = default_lib.root / row["skin_body_albedo"]
    same, mask = adjusted_skin(path, None, np.ones(3), np.zeros(3))
    shifted, _ = adjusted_skin(path, None, np.ones(3), np.array([-10.0, 0.0, 0.0]))
    dl = (linear_to_lab(shifted) - linear_to_lab(same))[..., 0][mask]
    assert mask.mean() > 0.5 and abs(np.median(dl) + 10.0) < 0.5
    assert np.ptp(same[~mask], axis=0).max() < 1e-6  # the gutter holds one colour, the skin's mean


@pytest.mark.parametrize(
    ("text", "expected"),
    [("0:10", (0, 10)), ("3", (3, 4)), (":2", (0, 2)), ("4:", (4, None)), (None, (0, None)), ("", (0, None))],
)  # fmt: skip
def test_parse_rows(text, expected):
    assert parse_rows(text) == expected


@pytest.mark.parametrize("text", ["a:b", "5:5", "-1:3", "4:2", "x:", "-2:"])
def test_parse_rows_errors(text):
    with pytest.raises(BadArgument, match="--rows"):
        parse_rows(text)


def test_errors_name_the_problem(default_lib, recipes, tmp_path):
    with pytest.raises(BadArgument, match="out of range"):
        build_scenes(default_lib, recipes, (50, 60), tmp_path)
    not_recipes = tmp_path / "poses.parquet"
    pq.write_table(pa.table({"x": [1]}), not_recipes)
    with pytest.raises(AssetkitError, match="not a recipe table"):
        build_scenes(default_lib, not_recipes, (0, 1), tmp_path)
    other = tmp_path / "model.npz"
    other.write_bytes((default_lib.root / "sources/identity/smplh_male.npz").read_bytes())
    with pytest.raises(AssetkitError, match="not the neutral model the library's body fit used"):
        build_scenes(default_lib, recipes, (0, 1), tmp_path, body_model=other)
    t = pq.read_table(next(recipes.glob("*.parquet")))
    env = t.set_column(t.schema.get_field_index("env_id"), "env_id", pa.array(["studio_01"] * t.num_rows))
    pq.write_table(env, tmp_path / "env.parquet")
    with pytest.raises(AssetkitError, match="names environment 'studio_01', which the environments catalog"):
        build_scenes(default_lib, tmp_path / "env.parquet", (0, 1), tmp_path / "s", validate=False)


def test_cli_scene(default_lib, recipes, bare_recipes, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from assetkit.cli.app import app

    monkeypatch.setenv("ASSETKIT_LIBRARY", str(default_lib.root))
    res = CliRunner().invoke(app, ["scene", str(recipes), "--rows", "1", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "wrote 1 scene(s)" in res.output and (tmp_path / "row_000000001.usdc").is_file()
    assert "defaults used" not in res.output
    bare = CliRunner().invoke(app, ["scene", str(bare_recipes), "--rows", "0", "--out", str(tmp_path / "bare")])
    assert bare.exit_code == 0 and "defaults used" in bare.output, bare.output
    bad = CliRunner().invoke(app, ["scene", str(recipes), "--rows", "x", "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "--rows" in bad.output


def test_same_row_same_bytes(default_lib, recipes, tmp_path):
    a = build_scenes(default_lib, recipes, (1, 2), tmp_path / "a", validate=False)[0]
    b = build_scenes(default_lib, recipes, (1, 2), tmp_path / "b", validate=False)[0]
    for rel in ("row_000000001.usdc", "row_000000001/body_albedo.png"):
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel
    assert a.garments == b.garments


@pytest.mark.parametrize(
    ("kwargs", "text"),
    [({"samples": 0}, "--samples"), ({"device": "GPU"}, "--device"), ({"passes": ("normals",)}, "unknown pass")],
)
def test_render_arguments_checked_first(tmp_path, kwargs, text):
    from assetkit.render import render_scenes

    with pytest.raises(BadArgument, match=text):
        render_scenes([tmp_path / "x.usdc"], tmp_path, **kwargs)


def test_expression_blend_shapes_where_the_model_has_them(default_lib, recipes, tmp_path):
    """A model with ``exprdirs`` gets one BlendShape per expression, weighted by the row; UsdSkel's
    skinning then equals LBS of ``rest + Σ w_k exprdirs_k``. Both validators stay clean."""
    import shutil

    from pxr import Usd, UsdGeom, UsdSkel

    from assetkit.scene.build import build_scene
    from assetkit.usd import validate_usd

    src = default_lib.root / "sources/identity/smplh_neutral.npz"
    with np.load(src) as npz:
        arrays = dict(npz)
    rng = np.random.default_rng(4)
    record = pq.read_table(next(recipes.glob("*.parquet"))).slice(0, 1).to_pylist()[0]
    k = min(5, len(record["pose_expression"]))
    arrays["exprdirs"] = rng.normal(0, 0.003, (arrays["v_template"].shape[0], 3, k))
    np.savez(tmp_path / "expr_model.npz", **arrays)
    model = load_body_model(tmp_path / "expr_model.npz")
    record.update({c: None for c in record if c.startswith("outfit_")})
    settings = settings_of(record, set(record), 0)
    result = build_scene(default_lib, model, record, set(record), settings, tmp_path / "s.usdc", row=0)
    findings = [f for f in validate_usd(result.path) if f.severity in ("error", "warning")]
    assert findings == []
    baked = tmp_path / "baked.usdc"
    shutil.copy(result.path, baked)
    stage = Usd.Stage.Open(str(baked))
    body = UsdGeom.Mesh(stage.GetPrimAtPath("/Scene/Human/Body"))
    assert len(UsdSkel.BindingAPI(body.GetPrim()).GetBlendShapesAttr().Get()) == k
    rest = np.array(body.GetPointsAttr().Get())
    UsdSkel.BakeSkinning(stage.Traverse())
    got = np.array(body.GetPointsAttr().Get(0))
    w = np.asarray(record["pose_expression"][:k])
    shaped = rest + arrays["exprdirs"] @ w
    joints = model.rest_joints(model.shaped(np.asarray(record["body_betas"])))
    pose = np.concatenate(
        [
            np.asarray(record[c])
            for c in ("pose_root_orient", "pose_body_pose", "pose_left_hand_pose", "pose_right_hand_pose")
        ]
    )
    world = model.world_transforms(joints, pose.reshape(-1, 3), np.asarray(record["pose_trans"]))
    np.testing.assert_allclose(got, model.pose_vertices(shaped, joints, world), atol=1e-4)


def test_scenes_of_a_bundle_reference_the_bundle(default_lib, recipes, tmp_path):
    """Built from a bundle, a scene's textures, payloads and catalogs are the bundle's own files."""
    from pxr import UsdUtils

    from assetkit.recipes.bundle import make_bundle

    make_bundle(recipes, tmp_path / "bundle", library=default_lib, link=False)
    r = build_scenes(default_lib, tmp_path / "bundle" / "recipes", (0, 1), tmp_path / "scenes")[0]
    assert r.validation_errors == [] and r.validation_warnings == [], r.validation_errors + r.validation_warnings
    layers, assets, unresolved = UsdUtils.ComputeAllDependencies(r.path)
    assert unresolved == []
    outside = [
        p for p in [*(layer.realPath for layer in layers), *assets]
        if not (Path(p).resolve().is_relative_to((tmp_path / "bundle").resolve())
                or Path(p).resolve().is_relative_to((tmp_path / "scenes").resolve()))
    ]  # fmt: skip
    assert outside == []
    assert any("bundle/data/" in str(a) for a in assets)  # the skin and garment maps came from it
