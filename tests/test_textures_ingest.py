"""Texture ingest: layout, formats and colour spaces, masks, catalog/USD, re-ingest, bad input."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from assetkit.ingest import IngestOptions, ingest
from assetkit.layout import ensure_layout
from assetkit.library import Library
from assetkit.textures import imageio
from assetkit.textures.catalog import read_catalog
from assetkit.textures.ingest import claims_directory
from assetkit.textures.skintone import linear_to_srgb8
from tests.texture_fixtures import make_root, skin8, write_image


def _lib(tmp_path: Path) -> Library:
    return Library(tmp_path / "lib")


def _by_asset(report):
    return {o.asset_id: o for o in report.outcomes if o.asset_id}


@pytest.fixture
def root(tmp_path):
    return make_root(
        tmp_path / "src",
        {"f1": ((200, 150, 120), "male"), "f2": ((120, 80, 60), "female")},
        {"b1": ((205, 152, 118), "male"), "b2": ((110, 75, 55), None)},
    )


def test_ingest_happy_path_and_catalog(tmp_path, root):
    lib = _lib(tmp_path)
    report = ingest(lib, [root])
    assert report.counts == {"ingested": 4}
    cat = read_catalog(lib)
    assert sorted(cat.entries) == ["body/b1", "body/b2", "face/f1", "face/f2"]
    f1 = cat.entries["face/f1"]
    assert f1.gender == "male" and f1.source == "test" and f1.licence == "CC0"
    assert cat.entries["body/b2"].gender == "unknown"
    assert f1.mask_source == "alpha" and f1.maps["albedo"].colour_space == "sRGB"
    stored = lib.root / f1.maps["albedo"].file
    assert stored.is_file() and f1.maps["albedo"].file.startswith("data/textures/face/f1/albedo-")
    assert f1.maps["albedo"].source_file == "face/f1_albedo.png"
    # gutter excluded: 32x32 minus a 2-px border
    assert f1.stats.pixel_count == 28 * 28
    assert (lib.root / cat.stats_table).is_file()


def test_constant_albedo_stats_by_hand(tmp_path):
    root = tmp_path / "src"
    write_image(root / "face" / "c_albedo.png", np.full((8, 8, 3), (200, 150, 100), np.uint8))
    lib = _lib(tmp_path)
    assert ingest(lib, [root]).ok
    s = read_catalog(lib).entries["face/c"].stats
    np.testing.assert_allclose(s.srgb8_mean, (200, 150, 100), atol=1e-6)
    assert max(s.std_linear) < 1e-12
    # linear mean: ((v/255 + 0.055) / 1.055) ** 2.4
    np.testing.assert_allclose(s.mean_linear, [((v / 255 + 0.055) / 1.055) ** 2.4 for v in (200, 150, 100)], rtol=1e-6)


def test_catalog_validates_and_paths_are_relative(tmp_path, root):
    from pxr import Usd, UsdShade

    from assetkit.usd import validate_usd

    write_image(root / "body" / "b1_normal.png", np.full((32, 32, 3), (128, 128, 255), np.uint8))
    write_image(root / "body" / "b1_displacement.exr", np.full((32, 32, 1), 0.5, np.float32))
    lib = _lib(tmp_path)
    assert ingest(lib, [root]).ok
    path = lib.catalog("textures")
    findings = validate_usd(path)
    errors = [f for f in findings if f.severity == "error"]
    assert errors == [], errors
    assert [f for f in findings if f.severity == "warning"] == []
    stage = Usd.Stage.Open(str(path))
    mat = UsdShade.Material(stage.GetPrimAtPath("/Library/Textures/Body/b1"))
    surface = mat.ComputeSurfaceSource()[0]
    assert surface.GetIdAttr().Get() == "UsdPreviewSurface"
    albedo = UsdShade.Shader(stage.GetPrimAtPath("/Library/Textures/Body/b1/Albedo"))
    f = albedo.GetInput("file").Get()
    assert f.path.startswith("../data/textures/body/b1/albedo-") and Path(f.resolvedPath).is_file()
    assert albedo.GetInput("sourceColorSpace").Get() == "sRGB"
    assert (
        UsdShade.Shader(stage.GetPrimAtPath("/Library/Textures/Body/b1/Normal")).GetInput("sourceColorSpace").Get()
        == "raw"
    )
    assert stage.GetPrimAtPath("/Library/Textures/Body/b1/Displacement").IsValid()
    assert stage.GetPrimAtPath("/Library/Textures/Body/b1").GetAttribute("assetkit:skin:monk").Get() >= 1


def test_reingest_unchanged_is_noop_changed_replaces(tmp_path, root):
    lib = _lib(tmp_path)
    ingest(lib, [root])
    before = lib.catalog("textures").read_bytes()
    again = ingest(lib, [root])
    assert again.counts == {"unchanged": 4}
    assert lib.catalog("textures").read_bytes() == before
    old_file = lib.root / read_catalog(lib).entries["face/f1"].maps["albedo"].file
    write_image(root / "face" / "f1_albedo.png", skin8((90, 60, 40), 32))
    third = ingest(lib, [root])
    assert _by_asset(third)["face/f1"].status == "ingested"
    new = read_catalog(lib).entries["face/f1"]
    assert new.stats.srgb8_mean[0] < 120
    assert not old_file.exists() and (lib.root / new.maps["albedo"].file).is_file()


def test_changed_but_bad_keeps_previous_entry(tmp_path, root):
    lib = _lib(tmp_path)
    ingest(lib, [root])
    old = read_catalog(lib).entries["face/f1"]
    (root / "face" / "f1_albedo.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 10)
    report = ingest(lib, [root])
    o = _by_asset(report)["face/f1"]
    assert o.status == "rejected" and "previously ingested version is kept" in o.message
    kept = read_catalog(lib).entries["face/f1"]
    assert kept.content_sha256 == old.content_sha256 and (lib.root / kept.maps["albedo"].file).is_file()


def test_formats_and_colour_spaces_agree(tmp_path):
    rng = np.random.default_rng(3)
    enc = np.clip(0.6 + rng.normal(0, 0.02, (16, 16, 3)), 0.05, 1).astype(np.float64)
    enc[..., 1] *= 0.8
    enc[..., 2] *= 0.65
    root = tmp_path / "src"
    q8 = np.rint(enc * 255).astype(np.uint8)
    q16 = np.rint(enc * 65535).astype(np.uint16)
    write_image(root / "face" / "p8_albedo.png", q8)
    write_image(root / "face" / "p16_albedo.png", q16)
    write_image(root / "face" / "t16_albedo.tif", q16)
    write_image(root / "face" / "jpg_albedo.jpg", q8)
    lin = ((enc + 0.055) / 1.055) ** 2.4  # the sRGB curve above its linear toe (all values > 0.04)
    write_image(root / "face" / "half_albedo.exr", lin.astype(np.float16))
    write_image(root / "face" / "f32_albedo.tif", lin.astype(np.float32))
    lib = _lib(tmp_path)
    report = ingest(lib, [root])
    assert report.ok, report.rejected
    cat = read_catalog(lib).entries
    assert cat["face/half"].maps["albedo"].colour_space == "linear"
    assert cat["face/f32"].maps["albedo"].colour_space == "linear"
    assert cat["face/p16"].maps["albedo"].pixel_format == "uint16"
    ref = np.array(cat["face/p16"].stats.srgb8_mean)
    np.testing.assert_allclose(linear_to_srgb8(lin.reshape(-1, 3).mean(0)), ref, atol=0.05)
    for name, tol in (("p8", 0.3), ("t16", 0.01), ("half", 0.2), ("f32", 0.01), ("jpg", 3.0)):
        np.testing.assert_allclose(cat[f"face/{name}"].stats.srgb8_mean, ref, atol=tol, err_msg=name)


def test_mask_map_and_region_mask(tmp_path):
    root = tmp_path / "src"
    a = np.zeros((16, 16, 3), np.uint8)
    a[:, :8] = (200, 150, 120)  # left half skin
    a[:, 8:] = (40, 20, 20)  # right half "lips"
    write_image(root / "face" / "m_albedo.png", a)
    mask = np.zeros((16, 16, 1), np.uint8)
    mask[:, :8] = 255
    write_image(root / "face" / "m_mask.png", mask)
    write_image(root / "face" / "r_albedo.png", a)
    region = np.zeros((4, 4, 1), np.uint8)
    region[:, :2] = 255  # a lower-resolution region mask: left half
    write_image(tmp_path / "face_mask.png", region)
    lib = _lib(tmp_path)
    report = ingest(lib, [root], IngestOptions(face_mask=tmp_path / "face_mask.png"))
    assert report.ok, report.rejected
    cat = read_catalog(lib)
    for name, src in (("m", "map"), ("r", "region")):
        e = cat.entries[f"face/{name}"]
        assert e.mask_source == src
        np.testing.assert_allclose(e.stats.srgb8_mean, (200, 150, 120), atol=1e-6)
    assert "face" in cat.region_masks and (lib.root / cat.region_masks["face"][0]).is_file()
    # Later ingests use the stored region mask: nothing changes.
    assert ingest(lib, [root]).counts == {"unchanged": 2}


def test_bad_region_mask_is_rejected_others_ingested(tmp_path, root):
    write_image(tmp_path / "empty_mask.png", np.zeros((4, 4, 1), np.uint8))
    report = ingest(_lib(tmp_path), [root], IngestOptions(face_mask=tmp_path / "empty_mask.png"))
    assert [o.kind for o in report.rejected] == ["face-mask"]
    assert "selects no pixels" in report.rejected[0].message
    assert report.counts["ingested"] == 4


def test_large_maps_are_subsampled(tmp_path, monkeypatch):
    root = tmp_path / "src"
    write_image(root / "face" / "big_albedo.png", skin8((180, 130, 100), 128, noise=10, gutter=0))
    lib = _lib(tmp_path)
    assert ingest(lib, [root]).ok
    full = read_catalog(lib).entries["face/big"].stats
    monkeypatch.setattr(imageio, "STATS_MAX_PIXELS", 1024)
    monkeypatch.setattr(imageio, "CHUNK_BYTES", 128 * 3 * 7)  # 7-row chunks: the stride crosses chunk edges
    info, px, step = imageio.read_subsampled(root / "face" / "big_albedo.png", "albedo", max_pixels=1024)
    assert step == 4 and px.shape == (32, 32, 3)
    _, ref = imageio.read_full(root / "face" / "big_albedo.png", "albedo")
    np.testing.assert_array_equal(px, ref[::4, ::4])
    from assetkit.textures.checks import measure_set

    sub = measure_set({"albedo": root / "face" / "big_albedo.png"}, max_pixels=1024).stats
    np.testing.assert_allclose(sub.srgb8_mean, full.srgb8_mean, atol=1.5)


def test_claims_directory(tmp_path, root):
    assert claims_directory(root)
    (tmp_path / "clothing" / "shirt" / "tee").mkdir(parents=True)
    (tmp_path / "clothing" / "shirt" / "tee" / "asset.json").write_text("{}")
    assert not claims_directory(tmp_path / "clothing")
    (tmp_path / "amass" / "DS" / "S1").mkdir(parents=True)
    (tmp_path / "amass" / "DS" / "S1" / "a_poses.npz").write_bytes(b"PK\x03\x04")
    assert not claims_directory(tmp_path / "amass")
    (tmp_path / "face_only" / "face").mkdir(parents=True)
    (tmp_path / "face_only" / "face" / "readme.txt").write_text("x")
    assert not claims_directory(tmp_path / "face_only")


def _png_bytes(tmp_path: Path) -> bytes:
    p = write_image(tmp_path / "tmp_good.png", skin8((200, 150, 120), 32))
    data = p.read_bytes()
    p.unlink()
    return data


BAD_CASES = {
    "corrupt": ("UnreadableFile", "not a readable image"),
    "truncated": ("UnreadableFile", "corrupt or truncated"),
    "empty": ("EmptyFile", "empty"),
    "gif": ("UnsupportedFormat", "unsupported image format '.gif'"),
    "resolution": ("BadImage", "maps differ in resolution"),
    "nomask": ("BadImage", "selects no pixels"),
    "black": ("BadImage", "all black"),
    "grey": ("BadImage", "single-channel"),
    "noalbedo": ("BadImage", "no albedo map"),
    "dup": ("DuplicateAsset", "two files for the albedo map"),
    "Case": ("DuplicateAsset", "differ only in case"),
    "a..b": ("BadImage", "contains '..'"),
    "back\\slash": ("BadImage", "path separator"),
    "sidecar": ("BadSidecar", "unknown sidecar key 'colour'"),
    "gender": ("UnknownGender", "'robot'"),
    "json": ("BadSidecar", "not valid JSON"),
    "dirmap": ("NotAFile", "is a directory"),
}


def test_every_bad_set_is_rejected_alone(tmp_path):
    root = make_root(tmp_path / "src", {"good": ((200, 150, 120), "male")}, {"good": ((200, 150, 120), None)})
    face = root / "face"
    good = _png_bytes(tmp_path)
    (face / "corrupt_albedo.png").write_bytes(os.urandom(300))
    (face / "truncated_albedo.png").write_bytes(good[: len(good) // 2])
    (face / "empty_albedo.png").write_bytes(b"")
    (face / "gif_albedo.gif").write_bytes(b"GIF89a" + b"\0" * 20)
    write_image(face / "resolution_albedo.png", skin8((200, 150, 120), 32))
    write_image(face / "resolution_normal.png", np.full((16, 16, 3), 128, np.uint8))
    write_image(face / "nomask_albedo.png", skin8((200, 150, 120), 32))
    write_image(face / "nomask_mask.png", np.zeros((32, 32, 1), np.uint8))
    write_image(face / "black_albedo.png", np.zeros((32, 32, 3), np.uint8))
    write_image(face / "grey_albedo.png", np.full((32, 32, 1), 128, np.uint8))
    write_image(face / "noalbedo_normal.png", np.full((32, 32, 3), 128, np.uint8))
    write_image(face / "dup_albedo.png", skin8((200, 150, 120), 32))
    write_image(face / "dup_albedo.tif", skin8((200, 150, 120), 32))
    write_image(face / "Case_albedo.png", skin8((200, 150, 120), 32))
    write_image(face / "case_albedo.png", skin8((200, 150, 120), 32))
    write_image(face / "a..b_albedo.png", skin8((200, 150, 120), 32))
    write_image(face / "back\\slash_albedo.png", skin8((200, 150, 120), 32))
    for name, text in (
        ("sidecar", '{"gender": "male", "colour": "x"}'),
        ("gender", '{"gender": "robot"}'),
        ("json", '{"gender": '),
    ):
        write_image(face / f"{name}_albedo.png", skin8((200, 150, 120), 32))
        (face / f"{name}.json").write_text(text)
    (face / "dirmap_albedo.png").mkdir()
    # A Latin-1 file name (not UTF-8); OpenImageIO cannot take such a name, so rename at the OS level.
    tmp_png = write_image(face / "latin1_tmp.png", skin8((200, 150, 120), 32))
    os.rename(os.fsencode(tmp_png), os.fsencode(face) + b"/caf\xe9_albedo.png")
    lib = _lib(tmp_path)
    report = ingest(lib, [root])
    rejected = {o.asset_id: o for o in report.rejected}
    for name, (error, text) in BAD_CASES.items():
        key = f"face/{name}"
        assert key in rejected, (key, sorted(rejected))
        o = rejected[key]
        assert o.error == error, (name, o)
        assert text in o.message, (name, o.message)
        assert str(face) in o.path  # the message names the file
    assert rejected["face/case"].error == "DuplicateAsset"
    utf = [o for o in report.rejected if "not valid UTF-8" in o.message]
    assert len(utf) == 1 and "\\xe9" in utf[0].path
    assert sorted(read_catalog(lib).entries) == ["body/good", "face/good"]
    # The whole report prints (no surrogates reach a terminal).
    for o in report.outcomes:
        (o.path + o.message).encode("utf-8")


def test_duplicate_ids_across_roots(tmp_path):
    a = make_root(tmp_path / "a", {"x": ((200, 150, 120), None)}, {})
    b = make_root(tmp_path / "b", {"x": ((100, 80, 60), None), "y": ((100, 80, 60), None)}, {})
    report = ingest(_lib(tmp_path), [a, b])
    assert [o.error for o in report.rejected] == ["DuplicateAsset", "DuplicateAsset"]
    assert report.counts["ingested"] == 1


def test_cli_ingest_exit_code_and_summary(tmp_path, root):
    from typer.testing import CliRunner

    from assetkit.cli import app

    (root / "face" / "bad_albedo.png").write_bytes(b"not an image at all")
    res = CliRunner().invoke(app, ["ingest", str(root), "--library", str(tmp_path / "lib")])
    assert res.exit_code == 1
    assert "4 ingested" in res.stdout and "1 rejected" in res.stdout
    assert "bad_albedo.png" in res.stderr


def test_default_library_textures_cover_all_monk_tones(tmp_path):
    from assetkit.default_library.textures import make_sources

    roots = make_sources(tmp_path / "sources", 7)
    lib = _lib(tmp_path)
    report = ingest(lib, roots, IngestOptions(workers=2))
    assert report.ok, report.rejected
    cat = read_catalog(lib)
    for region in ("face", "body"):
        entries = cat.sorted_entries(region)
        assert {e.stats.monk for e in entries} == set(range(1, 11)), region
        assert {"male", "female", "neutral"} <= {e.gender for e in entries}
        assert all(max(e.stats.lab_std) > 0.2 for e in entries)  # mild within-texture variation
    assert {e.mask_source for e in cat.sorted_entries("face")} == {"map"}


def test_stats_table_and_catalog_agree(tmp_path, root):
    from assetkit.textures.index import load_index

    lib = _lib(tmp_path)
    ingest(lib, [root])
    ix = load_index(lib)
    cat = read_catalog(lib)
    for i, tid in enumerate(ix.ids):
        np.testing.assert_allclose(ix.srgb8_mean[i], cat.entries[tid].stats.srgb8_mean)
        assert ix.files["albedo"][i] == cat.entries[tid].maps["albedo"].file
    shutil.rmtree(lib.root / "data" / "textures" / "face")  # QA would flag this; the index still loads
    assert load_index(lib).ids.size == 4


def test_crash_before_catalog_commit_leaves_previous_state(tmp_path, root, monkeypatch):
    import assetkit.textures.ingest as tingest
    from assetkit.textures.index import load_index

    lib = _lib(tmp_path)
    ingest(lib, [root])
    before = lib.catalog("textures").read_bytes()
    write_image(root / "face" / "f1_albedo.png", skin8((90, 60, 40), 32))
    write_image(root / "face" / "new_albedo.png", skin8((90, 60, 40), 32))

    def boom(*a, **k):
        raise RuntimeError("killed")

    monkeypatch.setattr(tingest, "write_catalog", boom)
    with pytest.raises(RuntimeError):
        ingest(lib, [root])
    assert lib.catalog("textures").read_bytes() == before
    ix = load_index(lib)  # the old catalog's stats table is still there
    assert "face/new" not in ix.ids and all((lib.root / f).is_file() for f in ix.files["albedo"])
    monkeypatch.undo()
    report = ingest(lib, [root])
    assert _by_asset(report)["face/new"].status == "ingested"
    assert "face/new" in load_index(lib).ids


def test_catalog_round_trip_with_awkward_names(tmp_path):
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from assetkit.textures.catalog import MapRecord, TextureCatalog, TextureEntry, write_catalog
    from assetkit.textures.skintone import SkinToneStats

    lib = _lib(tmp_path)
    ensure_layout(lib)
    names = st.text(st.characters(blacklist_categories=("Cs", "Cc")), min_size=1, max_size=12)

    @settings(max_examples=25, deadline=None)
    @given(st.lists(names, min_size=1, max_size=5, unique=True), st.floats(0, 100), st.integers(1, 10))
    def check(ids, v, monk):
        cat = TextureCatalog(stats_table="data/textures/stats-x.parquet")
        for i, name in enumerate(ids):
            stats = SkinToneStats(
                (v / 100, 0.2, 0.1),
                (0.01, 0.02, 0.03),
                (v, 2.0, 3.0),
                (50.0, v, 5.0),
                (1.0, 2.0, 3.0),
                float(i),
                monk,
                10 + i,
            )
            m = MapRecord(
                f"data/textures/face/{name}/albedo-abc.png",
                "sha256:00",
                f"face/{name}_albedo.png",
                8,
                8,
                3,
                "uint8",
                "sRGB",
            )
            cat.entries[f"face/{name}"] = TextureEntry(
                f"face/{name}", "face", name, "female", "src", "CC0", "sha256:11", {"albedo": m}, "alpha", stats, 1
            )
        write_catalog(lib, cat)
        back = read_catalog(lib)
        assert sorted(back.entries) == sorted(cat.entries)
        for k, e in cat.entries.items():
            b = back.entries[k]
            assert b.name == e.name and b.stats == e.stats and b.maps == e.maps and b.gender == "female"
        assert len({e.prim_path for e in back.entries.values()}) == len(ids)

    check()


def test_check_texture_set_findings_for_qa(tmp_path):
    from assetkit.textures.checks import check_texture_set

    d = tmp_path / "m"
    a = write_image(d / "x_albedo.png", skin8((200, 150, 120), 16))
    disp8 = write_image(d / "x_displacement.png", np.full((16, 16, 1), 128, np.uint8))
    small = write_image(d / "x_normal.png", np.full((8, 8, 3), 128, np.uint8))
    black = write_image(d / "k_albedo.png", np.zeros((16, 16, 3), np.uint8))
    assert check_texture_set({"albedo": a}, "face/x") == []
    f = check_texture_set({"albedo": a, "displacement": disp8}, "face/x")
    assert [(x.severity, x.check) for x in f] == [("warning", "displacement-8bit")] and f[0].asset == "face/x"
    f = check_texture_set({"albedo": a, "normal": small}, "face/x")
    assert f[0].severity == "error" and "differ in resolution" in f[0].message and f[0].file == str(small)
    f = check_texture_set({"albedo": black}, "face/k")
    assert [(x.check, x.message) for x in f] == [("BadImage", "albedo is all black")]
    assert check_texture_set({"normal": small})[0].message == "texture set has no albedo map"
    # ingest records the warning on the catalogued set
    root = tmp_path / "src"
    write_image(root / "body" / "w_albedo.png", skin8((200, 150, 120), 16))
    write_image(root / "body" / "w_displacement.png", np.full((16, 16, 1), 128, np.uint8))
    lib = _lib(tmp_path)
    report = ingest(lib, [root])
    assert "warning: displacement map is 8-bit" in _by_asset(report)["body/w"].message
    assert read_catalog(lib).entries["body/w"].warnings[0].startswith("displacement map is 8-bit")


def test_tiled_exr_reads_like_scanline(tmp_path):
    import OpenImageIO as oiio

    rng = np.random.default_rng(1)
    px = rng.uniform(0.05, 0.9, (40, 40, 3)).astype(np.float32)
    path = tmp_path / "tiled.exr"
    spec = oiio.ImageSpec(40, 40, 3, "half")
    spec.tile_width = spec.tile_height = 16
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    assert out.write_image(px)
    out.close()
    assert oiio.ImageInput.open(str(path)).spec().tile_width == 16
    info, sub, step = imageio.read_subsampled(path, "albedo", step=3)
    np.testing.assert_allclose(sub, px.astype(np.float16).astype(np.float32)[::3, ::3])
    assert info.colour_space == "linear"


def test_stats_table_schema_version_is_checked(tmp_path, root):
    import pyarrow.parquet as pq

    from assetkit.errors import SchemaVersionError
    from assetkit.tables import dumps_stable
    from assetkit.textures.index import load_index

    lib = _lib(tmp_path)
    ingest(lib, [root])
    path = lib.root / read_catalog(lib).stats_table
    t = pq.read_table(path)
    pq.write_table(t.replace_schema_metadata({"assetkit": dumps_stable({"schema_version": 99})}), path)
    with pytest.raises(SchemaVersionError, match="schema version 99"):
        load_index(lib)
