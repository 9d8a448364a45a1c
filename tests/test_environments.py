"""Environment library: latlong statistics against hand-derived values, ingest of good and bad
maps (per-file messages, nothing lost), the DomeLight catalog, info, QA and Blender import."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assetkit import usd
from assetkit.environments import latlong
from assetkit.environments.catalog import read_catalog
from assetkit.environments.sidecar import parse_sidecar
from assetkit.errors import BadImage, BadSidecar
from assetkit.ingest import ingest
from assetkit.library import Library

from .env_fixtures import sky, write_env, write_ldr

CONE_FRACTION = (1 - math.cos(math.radians(latlong.CONE_DEG))) / 2  # a cone's share of the sphere


# --- statistics ------------------------------------------------------------------------------
def test_uniform_map_reference_values():
    # a uniform sphere of luminance L: mean L, up-facing illuminance pi L (Lambert), cone share = its solid angle / 4pi
    s = latlong.compute_stats(np.full((128, 256, 3), 2.5, np.float32))
    assert s.mean_luminance == pytest.approx(2.5, rel=1e-6)
    assert s.illuminance_up == pytest.approx(math.pi * 2.5, rel=1e-6)
    assert s.upper_share == pytest.approx(0.5)
    assert s.dominant_share == pytest.approx(CONE_FRACTION, rel=0.1)
    assert s.lighting == "diffuse"


def test_solid_angles_sum_to_the_sphere():
    for h in (2, 7, 128, 1024):
        _, band, cos_band = latlong.row_geometry(h)
        assert band.sum() * 2 * math.pi == pytest.approx(4 * math.pi)
        assert cos_band.sum() * 2 * math.pi == pytest.approx(math.pi)  # ∫ max(0, cos θ) dΩ over the sphere


def test_direction_convention_matches_openexr_latlong():
    h, w = 64, 128
    d = latlong.directions(
        np.array([0, h - 1, h // 2, h // 2, h // 2]), np.array([0, 0, w // 2, w // 4, 3 * w // 4]), h, w
    )
    assert d[0, 1] > 0.99 and d[1, 1] < -0.99  # top row +Y, bottom row -Y
    assert d[2, 2] > 0.99  # centre column +Z
    assert d[3, 0] > 0.99 and d[4, 0] < -0.99  # a quarter to the right +X, three quarters -X


def test_sun_direction_and_share():
    sun = np.array([-0.5, 0.6, -0.4])
    rgb = sky(512, sun=tuple(sun))
    s = latlong.compute_stats(rgb)
    got = np.array(s.dominant_direction)
    assert np.degrees(np.arccos(np.clip(got @ (sun / np.linalg.norm(sun)), -1, 1))) < 0.5
    # the share is the sun's energy over the total, computed here independently with exact texel solid angles
    h, w = rgb.shape[:2]
    _, band, _ = latlong.row_geometry(h)
    energy = latlong.luminance(rgb).astype(np.float64) * band[:, None] * (2 * math.pi / w)
    sun_energy = energy[rgb[..., 0] == 2000.0].sum()
    assert s.dominant_share == pytest.approx(sun_energy / energy.sum(), rel=0.02)
    assert s.lighting == "directional"


@settings(max_examples=15, deadline=None)
@given(shift=st.integers(0, 255), seed=st.integers(0, 1000))
def test_rotation_about_y_moves_only_the_direction(shift, seed):
    # rolling the columns turns the environment about +Y: energies stay, the direction turns with it
    rgb = sky(256, seed=seed, sun=(0.4, 0.5, 0.3))
    a, b = latlong.compute_stats(rgb), latlong.compute_stats(np.roll(rgb, shift, axis=1))
    assert b.mean_luminance == pytest.approx(a.mean_luminance, rel=1e-5)
    assert b.illuminance_up == pytest.approx(a.illuminance_up, rel=1e-5)
    assert b.dominant_share == pytest.approx(a.dominant_share, rel=1e-3)
    angle = -2 * math.pi * shift / 256  # longitude decreases to the right
    c, s_ = math.cos(angle), math.sin(angle)
    x, y, z = a.dominant_direction
    turned = np.array([x * c + z * s_, y, -x * s_ + z * c])  # rotation about +Y by angle (x toward z... z toward x)
    assert np.allclose(b.dominant_direction, turned, atol=0.01)


def test_tone_map_is_srgb_preview():
    thumb = latlong.tone_map(sky(256))
    assert thumb.shape == (64, 128, 3) and thumb.dtype == np.uint8
    assert thumb[:32].mean() > 0 and thumb.max() <= 255


# --- header and texel checks ---------------------------------------------------------------
@pytest.mark.parametrize("value, word", [(np.nan, "NaN"), (np.inf, "infinite"), (-0.5, "negative")])
def test_bad_texels_are_counted_and_located(value, word):
    rgb = sky(256)
    rgb[5, 7, 1] = value
    rgb[9, 9, 0] = value
    with pytest.raises(BadImage, match=rf"2 {word} texel\(s\) \(first at row 5, column 7\)"):
        latlong.check_texels(rgb)


def test_sidecar_is_strict():
    assert parse_sidecar({}).setting == ""
    s = parse_sidecar(
        {"tags": ["a"], "licence": "CC0", "setting": "indoor", "rotation_offset_deg": 45, "exposure_ev": -1.5}
    )
    assert (s.tags, s.setting, s.rotation_offset_deg, s.exposure_ev) == (("a",), "indoor", 45.0, -1.5)
    with pytest.raises(BadSidecar) as exc:
        parse_sidecar({"setting": "garden", "exposure": 1, "rotation_offset_deg": "90", "tags": "sky"})
    msg = exc.value.message
    for part in (
        "unknown key 'exposure'",
        "'setting' must be one of indoor, outdoor",
        "'rotation_offset_deg' must be",
        "'tags' must be",
    ):
        assert part in msg
    with pytest.raises(BadSidecar, match="must hold a JSON object"):
        parse_sidecar([1])


# --- ingest ----------------------------------------------------------------------------------
def _lib_with(tmp_path: Path, maps: dict) -> tuple[Library, object]:
    env = tmp_path / "src" / "environments"
    for name, (rgb, suffix, sidecar) in maps.items():
        write_env(env, name, rgb, suffix, sidecar)
    lib = Library(tmp_path / "lib")
    return lib, ingest(lib, [tmp_path / "src"])


def test_ingest_good_and_bad_maps_per_file(tmp_path):
    bad_aspect = sky(256)[:100]
    black = np.zeros((128, 256, 3), np.float32)
    nan = sky(256)
    nan[3, 4] = np.nan
    lib, report = _lib_with(
        tmp_path,
        {
            "clear": (sky(256), ".exr", {"setting": "outdoor", "licence": "CC0", "exposure_ev": -1.0}),
            "radiance": (sky(256, seed=3, sun=(0, 1, 0.2)), ".hdr", None),
            "aspect": (bad_aspect, ".exr", None),
            "small": (sky(128), ".exr", None),
            "black": (black, ".exr", None),
            "nan": (nan, ".exr", None),
            "badside": (sky(256), ".exr", '{"setting": "moon"}'),
        },
    )
    env = tmp_path / "src" / "environments"
    write_ldr(env / "ldr.png")
    (env / "corrupt.exr").write_bytes((env / "clear.exr").read_bytes()[:300])
    (env / "orphan.json").write_text("{}")
    os.mkfifo(env / "pipe.exr")  # would block a reader that opened it
    report = ingest(lib, [tmp_path / "src"])
    by = {Path(o.path).name: o for o in report.outcomes}
    assert by["clear.exr"].status == "unchanged" and by["radiance.hdr"].status == "unchanged"
    rejected = {n: o.message for n, o in by.items() if o.status == "rejected"}
    assert set(rejected) == {
        "aspect.exr",
        "small.exr",
        "black.exr",
        "nan.exr",
        "badside.exr",
        "ldr.png",
        "corrupt.exr",
        "pipe.exr",
    }
    assert "twice as wide as high" in rejected["aspect.exr"]
    assert f"at least {latlong.MIN_WIDTH} texels wide" in rejected["small.exr"]
    assert "black" in rejected["black.exr"]
    assert "NaN texel" in rejected["nan.exr"]
    assert "'setting' must be one of indoor, outdoor" in rejected["badside.exr"]
    assert "uint8 LDR map" in rejected["ldr.png"]
    assert "corrupt" in rejected["corrupt.exr"] or "not a readable image" in rejected["corrupt.exr"]
    assert by["orphan.json"].status == "ignored"
    assert by["pipe.exr"].error == "NotAFile" and "FIFO" in by["pipe.exr"].message
    cat = read_catalog(lib)
    assert sorted(cat.entries) == ["clear", "radiance"]
    clear = cat.entries["clear"]
    assert clear.sidecar.exposure_ev == -1.0 and clear.setting == "outdoor" and clear.resolution == (256, 128)
    assert (lib.root / clear.map_file).is_file() and (lib.root / clear.thumbnail).is_file()


def test_rejected_change_keeps_the_catalogued_version(tmp_path):
    lib, report = _lib_with(tmp_path, {"sky": (sky(256), ".exr", None)})
    assert report.counts == {"ingested": 1}
    before = read_catalog(lib).entries["sky"]
    bad = sky(256)
    bad[0, 0] = -1
    write_env(tmp_path / "src" / "environments", "sky", bad)
    report = ingest(lib, [tmp_path / "src"])
    assert report.counts == {"rejected": 1} and "catalogued version is kept" in report.outcomes[0].message
    assert read_catalog(lib).entries["sky"].source_sha256 == before.source_sha256
    assert (lib.root / before.map_file).is_file()


def test_changed_map_replaces_the_version_and_removes_the_old(tmp_path):
    lib, _ = _lib_with(tmp_path, {"sky": (sky(256), ".exr", None)})
    old = read_catalog(lib).entries["sky"]
    write_env(tmp_path / "src" / "environments", "sky", sky(256, seed=9))
    assert ingest(lib, [tmp_path / "src"]).counts == {"ingested": 1}
    new = read_catalog(lib).entries["sky"]
    assert new.data_dir != old.data_dir and not (lib.root / old.data_dir).exists()


def test_duplicate_names_are_rejected(tmp_path):
    lib, report = _lib_with(tmp_path, {"a": (sky(256), ".exr", None)})
    write_env(tmp_path / "src" / "environments", "a", sky(256), ".hdr")
    report = ingest(lib, [tmp_path / "src"])
    assert [o.error for o in report.rejected] == ["DuplicateAsset"]


# --- catalog --------------------------------------------------------------------------------
def test_catalog_domelights_resolve_and_validate(tmp_path):
    from pxr import Usd, UsdLux

    lib, _ = _lib_with(tmp_path, {"sky": (sky(256), ".exr", {"rotation_offset_deg": 30.0, "exposure_ev": 0.5})})
    stage = Usd.Stage.Open(str(lib.root_layer))
    dome = UsdLux.DomeLight(stage.GetPrimAtPath("/Library/Environments/sky"))
    assert dome and dome.GetTextureFormatAttr().Get() == "latlong"
    assert Path(dome.GetTextureFileAttr().Get().resolvedPath).is_file()
    assert dome.GetExposureAttr().Get() == pytest.approx(0.5)
    assert dome.GetPrim().GetAttribute("xformOp:rotateY").Get() == pytest.approx(30.0)
    e = read_catalog(lib).entries["sky"]
    assert e.stats == latlong.compute_stats(latlong.read_map(lib.root / e.map_file)[1])
    findings = usd.validate_usd(lib.catalog("environments"))
    assert [f for f in findings if f.severity in ("error", "warning")] == []


def test_info_and_qa(tmp_path):
    from assetkit.info import library_info
    from assetkit.qa import run_qa

    lib, _ = _lib_with(
        tmp_path,
        {
            "sun": (sky(256), ".exr", {"setting": "outdoor", "licence": "CC0"}),
            "flat": (np.full((128, 256, 3), 0.5, np.float32), ".exr", None),
        },
    )
    info = library_info(lib)["environments"]
    assert info["maps"] == 2 and info["settings"] == {"outdoor": 1, "unspecified": 1}
    assert info["lighting"] == {"diffuse": 1, "directional": 1}
    report = run_qa(lib, rules=["environments", "integrity.sha256"])
    got = {(f.rule, f.asset, f.outcome) for f in report.findings}
    assert ("environments.metadata", "flat", "warning") in got
    assert not [f for f in report.findings if f.rule == "environments.maps"]
    # a stored map changed on disk: the hash rule flags it and the map rule cannot check it
    stored = lib.root / read_catalog(lib).entries["sun"].map_file
    latlong.write_map(stored, sky(256, seed=5), "float")
    report = run_qa(lib, rules=["environments", "integrity.sha256"])
    got = {(f.rule, f.asset, f.outcome) for f in report.findings}
    assert ("environments.maps", "sun", "could-not-check") in got
    assert any(r == "integrity.sha256" and a == "sun" for r, a, _ in got)


# --- Blender ----------------------------------------------------------------------------------
BLENDER_SCRIPT = """
import sys, bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.context.scene.world = bpy.data.worlds.new("World")
bpy.ops.wm.usd_import(filepath=sys.argv[-1], create_world_material=True)
nodes = bpy.context.scene.world.node_tree.nodes
print("ENV", [bpy.path.abspath(n.image.filepath) for n in nodes if n.bl_idname == "ShaderNodeTexEnvironment"])
"""


@pytest.mark.blender
def test_blender_imports_the_catalog_as_world_lighting(tmp_path):
    import importlib.util

    if importlib.util.find_spec("bpy") is None:  # not imported here: Blender runs in its own process
        pytest.skip("bpy (Blender as a Python module) is not installed")
    lib, _ = _lib_with(tmp_path, {"sky": (sky(256), ".exr", None)})
    script = tmp_path / "imp.py"
    script.write_text(BLENDER_SCRIPT)
    out = subprocess.run(
        [sys.executable, str(script), "--", str(lib.catalog("environments"))],
        capture_output=True,
        text=True,
        timeout=300,
    )
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("ENV")]
    assert line, out.stdout + out.stderr
    images = eval(line[0][4:])  # a printed list of strings
    assert [Path(p).resolve() for p in images] == [(lib.root / read_catalog(lib).entries["sky"].map_file).resolve()]


def test_coverage_balance_and_report_thumbnails(tmp_path):
    from assetkit.qa import run_qa
    from assetkit.qa.report_html import report_to_html

    flat = np.full((128, 256, 3), 0.5, np.float32)
    lib, _ = _lib_with(
        tmp_path,
        {
            "a": (sky(256), ".exr", {"setting": "outdoor", "licence": "CC0"}),
            "b": (sky(256, seed=2), ".exr", {"setting": "outdoor", "licence": "CC0"}),
            "c": (flat, ".exr", {"setting": "outdoor", "licence": "CC0", "exposure_ev": 3.0}),
        },
    )
    report = run_qa(lib, rules=["coverage.environments"])
    msgs = {f.asset: f.message for f in report.findings}
    assert "indoor maps are 0%" in msgs["settings"]
    cov = report.coverage["environments"]
    assert cov["lighting"] == {"directional": 2, "diffuse": 1}
    # mean luminance times 2^exposure: the flat map (0.5 * 8 = 4) against the dimmest sky
    dimmest = min(read_catalog(lib).entries[k].stats.mean_luminance for k in "ab")
    assert cov["luminance_spread_stops"] == pytest.approx(math.log2(4.0 / dimmest))
    html = report_to_html(report)
    assert html.count('alt="a"') == 1 and "data:image/png;base64," in html
