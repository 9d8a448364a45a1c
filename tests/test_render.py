"""Rendering scenes with Blender's Cycles (bpy): image size, coverage, colour fidelity, shadows, environments.

One Blender process renders the module's four scenes (96x72, 16 samples). Marked ``blender``, not
``slow``, so the default run includes it; skipped with the reason when bpy (the ``render``
extra) is not installed, and ``.ci/run`` installs it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pyarrow.parquet as pq
import pytest

from assetkit.render import bpy_available, read_exr_passes, render_scenes
from assetkit.scene import SceneOptions, head_faces
from assetkit.scene.body import load_body_model
from assetkit.scene.build import build_scene
from assetkit.scene.rows import settings_of

pytestmark = [
    pytest.mark.blender,
    pytest.mark.skipif(not bpy_available(), reason="bpy is not installed (pip install 'assetkit[render]')"),
]
SIZE = (96, 72)
ALBEDO_SRGB8 = (196, 146, 118)  # a mid skin tone
MAX_DELTA_E = 3.0  # median ΔE2000, rendered skin vs its albedo, uniform white dome, diffuse skin


def _constant_png(path, rgb):
    import OpenImageIO as oiio

    px = np.empty((64, 64, 3), np.uint8)
    px[:] = rgb
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(64, 64, 3, "uint8"))
    out.write_image(px)
    out.close()
    return path


@pytest.fixture(scope="module")
def rendered(default_lib, tmp_path_factory):
    from assetkit.recipes.params import RecipeParams
    from assetkit.recipes.shards import write_recipes

    tmp = tmp_path_factory.mktemp("render")
    write_recipes(default_lib, RecipeParams(n=6, seed=11), tmp / "recipes")
    table = pq.read_table(next((tmp / "recipes").glob("*.parquet")))
    model = load_body_model(default_lib.root / "sources/identity/smplh_neutral.npz")
    heads = head_faces(model)
    columns = set(table.column_names)
    rows = table.to_pylist()
    other = next(r for r in rows[1:] if r["env_id"] != rows[0]["env_id"])  # a row under another environment
    # The colour scene: no garments, no adjustment, one constant albedo on body and face.
    plain = dict(rows[0])
    plain.update({c: None for c in columns if c.startswith("outfit_")})
    tex = str(_constant_png(tmp / "albedo.png", ALBEDO_SRGB8))
    plain.update(skin_body_albedo=tex, skin_face_albedo=tex, skin_body_mask=None,
                 skin_adjust_scale=[1.0, 1.0, 1.0], skin_adjust_offset=[0.0, 0.0, 0.0])  # fmt: skip
    specs = {
        "sky": (rows[0], SceneOptions(size=SIZE)),  # the row's own environment (the library's)
        "other": (other, SceneOptions(size=SIZE)),
        "white": (plain, SceneOptions(environment="builtin:uniform", ground_plane=False, diffuse=True, size=SIZE)),
        "sun0": (rows[0], SceneOptions(environment="builtin:sun", env_rotation_deg=0.0, ground_plane=True, size=SIZE)),
        "sun90": (
            rows[0],
            SceneOptions(environment="builtin:sun", env_rotation_deg=90.0, ground_plane=True, size=SIZE),
        ),
    }
    paths = {}
    for name, (record, options) in specs.items():
        settings = settings_of(record, columns, 0)
        settings = dataclasses.replace(settings, camera_yaw_deg=0.0, camera_pitch_deg=15.0)
        r = build_scene(default_lib, model, record, columns, settings, tmp / "scenes" / f"{name}.usdc",
                        row=0, head_faces=heads, options=options)  # fmt: skip
        paths[name] = r.path
    results = render_scenes(list(paths.values()), tmp / "out", samples=16, passes=("depth", "segmentation"))
    by_name = {}
    for name, r in zip(paths, results, strict=True):
        assert r.error is None, r.error
        by_name[name] = (_png(r.png), read_exr_passes(r.exr))
    return by_name


def _png(path):
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    return np.asarray(buf.get_pixels(oiio.UINT8)).reshape(buf.spec().height, buf.spec().width, -1)


def test_image_has_the_rows_size(rendered):
    png, passes = rendered["sky"]
    assert png.shape == (SIZE[1], SIZE[0], 3)
    assert passes["depth"].shape == passes["segmentation"].shape == (SIZE[1], SIZE[0])


def test_subject_covers_a_plausible_share(rendered):
    for name in ("sky", "sun0", "white"):
        seg = rendered[name][1]["segmentation"]
        share = float((seg == 1).mean())
        assert 0.02 < share < 0.6, (name, share)
        depth = rendered[name][1]["depth"][seg == 1]
        assert np.all((depth > 0.5) & (depth < 20.0))  # metres from the camera


def test_white_dome_reproduces_the_albedo(rendered):
    """A diffuse surface under a uniform white dome (radiance 1) reflects its albedo: the skin's
    median pixel is within MAX_DELTA_E of the texture (occlusion in folds only darkens a few)."""
    from assetkit.textures.delta import ciede2000_delta
    from assetkit.textures.skintone import decoding_lut, linear_to_lab

    png, passes = rendered["white"]
    body = _interior(passes["segmentation"] == 1)  # edge pixels blend in the white background
    assert body.sum() >= 20
    rgb = np.median(passes["combined"][..., :3][body], axis=0)
    expected = decoding_lut(8)[np.array(ALBEDO_SRGB8)]
    delta = float(ciede2000_delta(linear_to_lab(rgb[None]), linear_to_lab(expected[None].astype(np.float64)))[0])
    print(f"white dome: median ΔE2000 {delta:.2f} over {int(body.sum())} interior skin pixels")
    assert delta < MAX_DELTA_E, (rgb, expected, delta)
    png_median = np.median(png[body].astype(float), axis=0)
    assert np.abs(png_median - ALBEDO_SRGB8).max() < 12  # the PNG is the same, sRGB-encoded


def _interior(mask):
    """Pixels of ``mask`` whose four neighbours are in it too."""
    inner = mask.copy()
    inner[1:] &= mask[:-1]
    inner[:-1] &= mask[1:]
    inner[:, 1:] &= mask[:, :-1]
    inner[:, :-1] &= mask[:, 1:]
    return inner


def test_rotating_the_sun_moves_the_ground_shadow(rendered):
    """The built-in sun sits at +X (a quarter of the map's width, the latlong convention); the camera
    looks down -Z with +X to the right. Unrotated, the shadow falls to the left of the body (-X);
    rotated 90° about +Y the sun goes to -Z, behind the body, and the shadow comes towards the
    camera: lower in the image."""

    def centroids(name):
        png, passes = rendered[name]
        lum = png.astype(float).mean(axis=2)
        seg = passes["segmentation"]
        ground = seg == 0
        lower = np.zeros_like(ground)
        lower[SIZE[1] // 2 :] = True  # the ground fills the lower half of the frame
        region = ground & lower
        dark = region & (lum < 0.6 * np.median(lum[region]))
        assert dark.sum() >= 5, name
        ys, xs = np.nonzero(dark)
        by, bx = np.nonzero(seg == 1)
        return np.array([xs.mean(), ys.mean()]), np.array([bx.mean(), by.max()])

    shadow0, body0 = centroids("sun0")
    shadow90, body90 = centroids("sun90")
    assert np.linalg.norm(shadow0 - shadow90) > 4.0  # pixels, in a 96-wide image
    assert shadow0[0] < body0[0] - 3  # sun at +X: shadow on the left
    assert abs(shadow90[0] - body90[0]) < abs(shadow0[0] - body0[0])  # sun behind: shadow not sideways
    assert shadow90[1] > shadow0[1]  # ... but towards the camera


def test_rows_with_different_environments_differ(rendered):
    """Two rows whose env_id differ, and one row under its own environment and the built-in sun sky
    (same geometry: only the lighting changed)."""
    a, b = rendered["sky"][0].astype(float), rendered["other"][0].astype(float)
    assert np.abs(a - b).mean() > 10.0
    sun = rendered["sun0"][0].astype(float)
    assert np.abs(a - sun).mean() > 10.0
