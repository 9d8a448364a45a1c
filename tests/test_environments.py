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
from assetkit.environments import latlong, measure
from assetkit.environments.catalog import read_catalog
from assetkit.environments.sidecar import parse_sidecar
from assetkit.errors import BadImage, BadSidecar
from assetkit.ingest import ingest
from assetkit.ingest_types import IngestOptions
from assetkit.library import Library

from .env_fixtures import sky, write_env, write_ldr

CONE_FRACTION = (1 - math.cos(math.radians(latlong.CONE_DEG))) / 2  # a cone's share of the sphere


# --- statistics ------------------------------------------------------------------------------
def test_uniform_map_reference_values():
    # a uniform sphere of luminance L: mean L, up-facing illuminance pi L (Lambert), cone share = its solid angle / 4pi
    s = measure.compute_stats(np.full((128, 256, 3), 2.5, np.float32))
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
    s = measure.compute_stats(rgb)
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
    a, b = measure.compute_stats(rgb), measure.compute_stats(np.roll(rgb, shift, axis=1))
    assert b.mean_luminance == pytest.approx(a.mean_luminance, rel=1e-5)
    assert b.illuminance_up == pytest.approx(a.illuminance_up, rel=1e-5)
    assert b.dominant_share == pytest.approx(a.dominant_share, rel=1e-3)
    angle = -2 * math.pi * shift / 256  # longitude decreases to the right
    c, s_ = math.cos(angle), math.sin(angle)
    x, y, z = a.dominant_direction
    turned = np.array([x * c + z * s_, y, -x * s_ + z * c])  # rotation about +Y by angle (x toward z... z toward x)
    assert np.allclose(b.dominant_direction, turned, atol=0.01)


def test_tone_map_is_srgb_preview():
    thumb = measure.tone_map(sky(256))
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


def _reference_stats(rgb: np.ndarray) -> dict:
    """The statistics straight from their definitions, in float64 over every texel: each
    texel's direction and exact solid angle, the grid cell of most Y dΩ (the last row and column
    of cells holding the remainders), the cone about its centroid re-centred twice over the
    whole sphere (no window)."""
    h, w = rgb.shape[:2]
    y = rgb.astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722])
    v, u = np.mgrid[0:h, 0:w]
    d = latlong.directions(v, u, h, w)
    top = np.pi * (0.5 - np.arange(h) / h)
    band = np.sin(top) - np.sin(top - np.pi / h)  # sin lat_top - sin lat_bottom
    omega = np.repeat(band[:, None] * (2 * np.pi / w), w, axis=1)
    energy = y * omega
    up = 0.5 * (np.clip(np.sin(top), 0, None) ** 2 - np.clip(np.sin(top - np.pi / h), 0, None) ** 2)
    bh, bw = max(1, h // 32), max(1, w // 64)
    cell_row, cell_col = np.minimum(v // bh, h // bh - 1), np.minimum(u // bw, w // bw - 1)
    cells = np.zeros((h // bh, w // bw))
    np.add.at(cells, (cell_row, cell_col), energy)
    i, j = np.unravel_index(np.argmax(cells), cells.shape)
    in_cell = (cell_row == i) & (cell_col == j)
    axis = (d * (energy * in_cell)[..., None]).sum(axis=(0, 1))
    for _ in range(2):
        axis = axis / np.linalg.norm(axis)
        inside = d @ axis >= math.cos(math.radians(latlong.CONE_DEG)) - 1e-12  # texels on the edge are in
        share = energy[inside].sum() / energy.sum()
        axis = (d[inside] * energy[inside][:, None]).sum(axis=0)
    return {
        "mean_luminance": energy.sum() / (4 * math.pi),
        "illuminance_up": (y * up[:, None]).sum() * 2 * math.pi / w,
        "upper_share": energy[d[..., 1] > 0].sum() / energy.sum() if h % 2 == 0 else None,
        "max_luminance": y.max(),
        "dominant_share": share,
        "dominant_direction": axis / np.linalg.norm(axis),
    }


@settings(max_examples=30, deadline=None)
@given(
    h=st.integers(16, 160),
    sun=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(lambda s: np.linalg.norm(s) > 0.1),
    seed=st.integers(0, 1000),
    half=st.booleans(),
)
def test_statistics_match_a_float64_reference(h, sun, seed, half):
    # sun anywhere (poles included), any height (grid remainders), float16 or float32 texels
    rgb = sky(2 * h, seed=seed, sun=sun)
    if half:
        rgb = rgb.astype(np.float16)
    got, ref = measure.compute_stats(rgb), _reference_stats(rgb)
    for key in ("mean_luminance", "illuminance_up", "max_luminance", "dominant_share"):
        assert getattr(got, key) == pytest.approx(ref[key], rel=1e-6), key
    if ref["upper_share"] is not None:
        assert got.upper_share == pytest.approx(ref["upper_share"], rel=1e-6)
    assert np.allclose(got.dominant_direction, ref["dominant_direction"], atol=1e-6)


@settings(max_examples=25, deadline=None)
@given(
    h=st.integers(8, 300),
    half=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
    block=st.sampled_from([1, 300, 1 << 17]),
)
def test_measure_is_the_same_for_any_block_size_and_pixel_type(h, half, seed, block):
    # ingest's blocked pass gives the same bits whatever the block size, and a float16 map the
    # same as its float32 widening (so catalogs do not depend on how a map is visited)
    rng = np.random.default_rng(seed)
    rgb = rng.gamma(0.5, 1.0, (h, 2 * h, 3)) * rng.choice([1.0, 3000.0], (h, 2 * h, 1), p=[0.995, 0.005])
    pixels = rgb.astype(np.float16 if half else np.float32)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(measure, "BLOCK_TEXELS", block)
        stats, thumb = measure.measure_map(pixels)
    ref_stats, ref_thumb = measure.measure_map(pixels.astype(np.float32))
    assert stats == ref_stats
    assert thumb.tobytes() == ref_thumb.tobytes() == measure.tone_map(pixels).tobytes()


@pytest.mark.parametrize("h", [128, 600, 1024, 1152])
def test_thumbnail_averages_a_4x4_sample_of_each_footprint(h):
    # 600 and 1152 rows: footprints of 9 and 18 rows (not a multiple of 4) once broke the reshape
    rgb = np.random.default_rng(h).gamma(2.0, 0.5, (h, 2 * h, 3)).astype(np.float32)
    thumb = measure.tone_map(rgb)
    assert thumb.shape == (64, 128, 3)
    fy = h // 64
    sy = max(1, fy // 4)
    ky = fy // sy
    offsets = np.arange(ky) * sy
    i, j = 37, 101  # one pixel by hand: the mean of its sampled texels, exposed, Reinhard, sRGB
    rows = (np.arange(64)[:, None] * fy + offsets).ravel()
    cols = (np.arange(128)[:, None] * fy + offsets).ravel()  # footprints are square: w / 128 = h / 64
    small = rgb[np.ix_(rows, cols)].astype(np.float64).reshape(64, ky, 128, ky, 3).mean(axis=(1, 3))
    px = small[i, j]
    x = px * 0.18 / (small @ np.array([0.2126, 0.7152, 0.0722])).mean()
    x = x / (1 + x)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    assert np.abs(thumb[i, j].astype(int) - np.rint(srgb * 255)).max() <= 1


def test_half_widening_is_numpys_cast_for_every_half():
    # all 65536 float16 bit patterns (subnormals, -0, Inf, NaN payloads), as blocks of either kind
    every = np.arange(1 << 16, dtype=np.uint16).view(np.float16).reshape(1 << 8, 1 << 7, 2)[..., [0, 1, 1]]
    for block, clean in ((every[:124], True), (every, False), (every[::-1], False)):  # [:124]: the fast path
        out = np.empty(block.shape, np.float32)
        assert measure.widen(np.ascontiguousarray(block), out) is clean
        assert out.tobytes() == block.astype(np.float32).tobytes()


@pytest.mark.parametrize("value, word", [(np.nan, "NaN"), (np.inf, "infinite"), (-0.5, "negative")])
@pytest.mark.parametrize("dtype", [np.float16, np.float32])
def test_blocked_measure_reports_bad_texels(monkeypatch, value, word, dtype):
    monkeypatch.setattr(measure, "BLOCK_TEXELS", 4 * 256)  # blocks of 4 rows
    rgb = sky(256).astype(dtype)
    rgb[100, 7, 1] = value  # in the 26th block
    with pytest.raises(BadImage, match=rf"1 {word} texel\(s\) \(first at row 100, column 7\)"):
        measure.measure_map(rgb)


def test_bad_texels_of_every_kind_are_counted_over_blocks(monkeypatch):
    monkeypatch.setattr(measure, "BLOCK_TEXELS", 4 * 256)  # blocks of 4 rows
    rgb = sky(256).astype(np.float16)
    rgb[9, 3, 0] = rgb[120, 200, 2] = -1.0  # two blocks
    rgb[50, 1] = np.inf  # all three channels of one texel: one texel
    rgb[2, 250, 1] = rgb[2, 251, 1] = np.nan
    pattern = (
        r"2 NaN texel\(s\) \(first at row 2, column 250\), 1 infinite texel\(s\) \(first at row 50, column 1\), "
        r"2 negative texel\(s\) \(first at row 9, column 3\)"
    )
    with pytest.raises(BadImage, match=pattern):
        measure.measure_map(rgb)


def test_negative_zero_is_not_negative():
    rgb = sky(256).astype(np.float16)
    rgb[3, 3, 0] = -0.0  # a sign bit on a zero: the half fast path's check sends the block to numpy's cast
    assert measure.compute_stats(rgb) == measure.compute_stats(np.abs(rgb))


def test_overflowing_sums_are_rejected():
    rgb = np.full((128, 256, 3), 3e38, np.float32)  # finite texels whose luminance sums are not
    with pytest.raises(BadImage, match="overflow"):
        measure.measure_map(rgb)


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


@pytest.mark.parametrize("suffix, pixel_format", [(".exr", "half"), (".exr", "float"), (".hdr", "float")])
def test_file_measured_block_by_block_as_decoded_whole(tmp_path, monkeypatch, suffix, pixel_format):
    path = tmp_path / f"m{suffix}"
    latlong.write_map(path, sky(512, seed=4), pixel_format)
    monkeypatch.setattr(measure, "BLOCK_TEXELS", 5 * 512)  # blocks of 5 rows: not a multiple of EXR's 16-row chunks
    header, stats, thumb = measure.measure_file(path)
    whole = latlong.decode_map(path)[1]
    assert header.pixel_format == pixel_format and whole.dtype == (np.float16 if pixel_format == "half" else np.float32)
    ref_stats, ref_thumb = measure.measure_map(whole)
    assert stats == ref_stats and thumb.tobytes() == ref_thumb.tobytes()


@pytest.mark.parametrize("tile", [64, 48])
def test_tiled_and_mipmapped_exrs_are_measured(tmp_path, tile):
    # texture tools write tiled, MIP-mapped latlong EXRs: level 0 is read in bands of whole tiles
    import OpenImageIO as oiio

    rgb = sky(512, seed=1)
    path = tmp_path / "tiled.exr"
    spec = oiio.ImageSpec(512, 256, 3, "half")
    spec.tile_width = spec.tile_height = tile
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(rgb)
    out.close()
    header, stats, thumb = measure.measure_file(path)
    assert (header.width, header.height) == (512, 256)
    assert stats == measure.compute_stats(rgb.astype(np.float16))
    assert np.array_equal(latlong.decode_map(path)[1], rgb.astype(np.float16))
    mip = tmp_path / "mip.exr"
    assert oiio.ImageBufAlgo.make_texture(oiio.MakeTxEnvLatl, oiio.ImageBuf(str(path)), str(mip), oiio.ImageSpec())
    assert measure.measure_file(mip)[1] == measure.compute_stats(latlong.decode_map(mip)[1])


@pytest.mark.parametrize("tile", [0, 32])
def test_data_window_away_from_the_origin_is_read(tmp_path, tile):
    # an EXR's pixels may sit at a data window offset from (0, 0) (cropped renders): rows are
    # addressed in its coordinates
    import OpenImageIO as oiio

    rgb = sky(256, seed=5)
    path = tmp_path / "offset.exr"
    spec = oiio.ImageSpec(256, 128, 3, "half")
    spec.x, spec.y = 7, 33
    spec.tile_width = spec.tile_height = tile
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(rgb)
    out.close()
    assert measure.measure_file(path)[1] == measure.compute_stats(rgb.astype(np.float16))


def test_truncated_map_data_is_rejected_by_name(tmp_path):
    env = tmp_path / "src" / "environments"
    write_env(env, "sky", sky(512, seed=2))
    data = (env / "sky.exr").read_bytes()
    (env / "sky.exr").write_bytes(data[: len(data) // 2])  # the header and half of the chunks
    lib = Library(tmp_path / "lib")
    report = ingest(lib, [tmp_path / "src"])
    [o] = report.outcomes
    assert o.status == "rejected" and o.path.endswith("sky.exr")
    assert "corrupt or truncated" in o.message or "not a readable image" in o.message


def test_catalog_bytes_do_not_depend_on_threads(tmp_path):
    env = tmp_path / "src" / "environments"
    for k in range(5):
        write_env(env, f"sky{k}", sky(256, seed=k, sun=(0.2 * k - 0.4, 0.7, 0.3)), ".exr", {"setting": "outdoor"})
    layers = []
    for workers in (1, 3):
        lib = Library(tmp_path / f"lib{workers}")
        assert ingest(lib, [tmp_path / "src"], IngestOptions(workers=workers)).counts == {"ingested": 5}
        layers.append((lib.catalog("environments").read_bytes(), sorted((lib.root / "data").rglob("*.png"))))
    assert layers[0][0] == layers[1][0]
    assert [p.read_bytes() for p in layers[0][1]] == [p.read_bytes() for p in layers[1][1]]


def test_png_thumbnail_round_trips():
    # written by hand: a second decoder (Pillow) must read back exactly the pixels
    import io

    from PIL import Image

    px = np.random.default_rng(0).integers(0, 256, (64, 128, 3), dtype=np.uint8)
    data = latlong.png_bytes(px)
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data == latlong.png_bytes(px.copy())
    back = np.asarray(Image.open(io.BytesIO(data)))
    assert back.dtype == np.uint8 and np.array_equal(back, px)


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
    assert e.stats == measure.compute_stats(latlong.read_map(lib.root / e.map_file)[1])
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


def test_a_copy_is_read_under_its_sources_name(tmp_path):
    """Ingest decodes its own copy of a map (a temp name in the library); every error, the
    decoder's own text included, names the source file instead."""
    from assetkit.errors import UnreadableFile

    env = tmp_path / "src" / "environments"
    write_env(env, "sky", sky(256))
    src = env / "corrupt.exr"
    src.write_bytes((env / "sky.exr").read_bytes()[:300])
    copy = tmp_path / ".tmp-copy" / "corrupt.exr"
    copy.parent.mkdir()
    copy.write_bytes(src.read_bytes())
    with pytest.raises(UnreadableFile) as err:
        latlong.MapReader(copy, named=src)
    assert err.value.path == str(src) and "not a readable image" in err.value.message
    assert ".tmp-copy" not in str(err.value)
    with pytest.raises(UnreadableFile) as plain:
        latlong.MapReader(copy)
    assert plain.value.path == str(copy)
