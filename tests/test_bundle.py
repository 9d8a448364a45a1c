"""Render bundles: recipes plus exactly the library files they reference, in a folder that opens
anywhere. A bundle moved to a fresh folder with its library deleted: every shard's USD opens with
every asset path resolved, every path column resolves, ``verify`` passes, and fails naming the
file after one byte of it changes."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.errors import AssetkitError, BadArgument, LibraryError, SchemaVersionError
from assetkit.library import Library
from assetkit.recipes.bundle import make_bundle, read_bundle, verify_bundle
from assetkit.recipes.params import RecipeParams
from assetkit.recipes.shards import read_manifest, resolve_path, write_recipes
from assetkit.tables import path_columns


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def moved(default_lib, tmp_path_factory):
    """(bundle folder, source library copy): recipes sampled with USD from a private copy of the
    default library, bundled, the bundle moved to a fresh folder and the library copy deleted."""
    tmp = tmp_path_factory.mktemp("bundle")
    lib = Library(tmp / "lib")
    shutil.copytree(default_lib.root, lib.root)
    params = RecipeParams(n=40, shards=2, frames_per_identity=2, outfit_per_frame=True)
    write_recipes(lib, params, tmp / "recipes", usd=True)
    result = make_bundle(tmp / "recipes", tmp / "b")
    assert result.rows == 40 and result.shards == 2 and result.usd_written == 0
    assert result.linked == result.library_files + 4  # same filesystem: hard links (+ 2 parquet, 2 usdc)
    dest = tmp_path_factory.mktemp("elsewhere") / "moved-bundle"
    shutil.copytree(tmp / "b", dest)  # a copy breaks the hard links, like a move to another machine
    shutil.rmtree(tmp / "b")
    shutil.rmtree(lib.root)
    shutil.rmtree(tmp / "recipes")
    return dest


def _unresolved_assets(stage_path: Path) -> list[str]:
    """Asset paths in the composed stage (payloads loaded) that do not resolve to a file."""
    from pxr import Sdf, Usd, UsdUtils

    _, _, unresolved = UsdUtils.ComputeAllDependencies(str(stage_path))
    bad = list(unresolved)
    stage = Usd.Stage.Open(str(stage_path), Usd.Stage.LoadAll)
    for prim in stage.Traverse():
        for attr in prim.GetAttributes():
            if attr.GetTypeName() == Sdf.ValueTypeNames.Asset:
                value = attr.Get()
                if value is not None and value.path and not (value.resolvedPath and Path(value.resolvedPath).is_file()):
                    bad.append(f"{attr.GetPath()}: {value.path}")
    return bad


def test_moved_bundle_shards_open_with_every_asset_resolved(moved):
    from pxr import Usd

    manifest = read_manifest(moved / "recipes")
    assert manifest["asset_root"] == ".."
    for s in manifest["shards"]:
        shard = moved / "recipes" / s["usd"]["file"]
        assert _unresolved_assets(shard) == []
        stage = Usd.Stage.Open(str(shard))
        rows = stage.GetPrimAtPath("/Recipes").GetChildren()
        assert len(rows) == s["rows"][1] - s["rows"][0]
        materials = [p for p in Usd.PrimRange(rows[0]) if p.GetTypeName() == "Material"]
        assert len(materials) >= 3  # face, body, and at least top+bottom or a one-piece


def test_moved_bundle_path_columns_resolve(moved):
    manifest = read_manifest(moved / "recipes")
    seen = 0
    for s in manifest["shards"]:
        table = pq.read_table(moved / "recipes" / s["file"])
        cols = path_columns(table.schema)
        assert cols == manifest["path_columns"]
        assert {"skin_face_albedo", "skin_body_albedo", "outfit_top_albedo", "outfit_headwear_payload"} <= set(cols)
        for col in cols:
            for value in pc.unique(table.column(col)).to_pylist():
                if value:
                    assert resolve_path(moved / "recipes", manifest, value).is_file(), (col, value)
                    seen += 1
    assert seen > 20


def test_bundle_holds_exactly_what_the_recipes_reference(moved):
    from pxr import Usd

    manifest = read_manifest(moved / "recipes")
    tables = [pq.read_table(moved / "recipes" / s["file"]) for s in manifest["shards"]]
    textures = {
        t for table in tables for c in ("skin_face_texture", "skin_body_texture") for t in table.column(c).to_pylist()
    }
    stage = Usd.Stage.Open(str(moved / "catalogs" / "textures.usda"))
    materials = [p for p in stage.Traverse() if p.GetTypeName() == "Material"]
    assert len(materials) == len(textures)  # the catalog pruned to the referenced sets
    listed = read_bundle(moved)["files"]
    data = {rel for rel in listed if rel.startswith("data/")}
    referenced = {
        v
        for table in tables
        for col in path_columns(table.schema)
        for v in pc.unique(table.column(col)).to_pylist()
        if v
    }
    assert referenced <= data
    # beyond the path columns, only files the pruned catalogs bind (none for the default library)
    assert data - referenced == set()


def test_moved_bundle_verifies_and_fails_after_one_byte_changes(moved, tmp_path):
    r = run("verify", moved)
    assert r.exit_code == 0, r.output
    assert "ok" in r.stdout
    bundle = tmp_path / "b"
    shutil.copytree(moved, bundle)
    victim = next(p for p in sorted((bundle / "data" / "textures").rglob("*.png")))
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 0x01
    victim.write_bytes(bytes(data))
    r = run("verify", bundle)
    assert r.exit_code == 1
    rel = victim.relative_to(bundle).as_posix()
    assert f"modified: {bundle / rel}" in r.stderr
    (bundle / "recipes" / "assets.usda").unlink()
    result = verify_bundle(bundle)
    assert result.modified == [rel] and result.missing == ["recipes/assets.usda"] and not result.ok
    (bundle / "extra.txt").write_text("x")
    assert verify_bundle(bundle).unlisted == ["extra.txt"]


def test_bundle_catalogs_validate_clean(moved):
    from assetkit.usd import validate_usd

    for name in ("library.usda", "textures.usda", "clothing.usda", "poses.usda"):
        findings = validate_usd(moved / "catalogs" / name)
        assert [f for f in findings if f.severity in ("error", "warning")] == [], name


def test_bundle_writes_usd_when_the_recipes_have_none_and_copies_on_request(default_lib, tmp_path):
    write_recipes(default_lib, RecipeParams(n=6, shards=1), tmp_path / "r")
    r = run("bundle", tmp_path / "r", "--out", tmp_path / "b", "--copy", "--json")
    assert r.exit_code == 0, r.output
    obj = json.loads(r.stdout)
    assert obj["usd_written"] == 1 and obj["linked"] == 0
    manifest = read_manifest(tmp_path / "b" / "recipes")
    usd_file = tmp_path / "b" / "recipes" / manifest["shards"][0]["usd"]["file"]
    assert _unresolved_assets(usd_file) == []
    some = next((tmp_path / "b" / "data").rglob("*.png"))
    assert os.stat(some).st_nlink == 1  # copied, not linked
    assert verify_bundle(tmp_path / "b").ok


def test_bundle_errors(default_lib, tmp_path):
    lib = Library(tmp_path / "lib")
    shutil.copytree(default_lib.root, lib.root)
    write_recipes(lib, RecipeParams(n=4), tmp_path / "r")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(BadArgument, match="new or empty folder"):
        make_bundle(tmp_path / "r", tmp_path / "full")
    with pytest.raises(AssetkitError, match="no manifest.json"):
        make_bundle(tmp_path / "full", tmp_path / "b")
    with pytest.raises(LibraryError, match="does not exist"):
        make_bundle(tmp_path / "r", tmp_path / "b", library=Library(tmp_path / "nolib"))
    # recipes of the previous recipe schema are refused with their version
    m = json.loads((tmp_path / "r" / "manifest.json").read_text())
    old = tmp_path / "old"
    shutil.copytree(tmp_path / "r", old)
    (old / "manifest.json").write_text(json.dumps({**m, "schema_version": 1}))
    with pytest.raises(SchemaVersionError, match="schema version 1 have no path columns.*sample them again"):
        make_bundle(old, tmp_path / "b")
    # the library changed after sampling: refused, nothing left behind
    lib.catalog("clothing").write_bytes(lib.catalog("clothing").read_bytes() + b"\n")
    r = run("bundle", tmp_path / "r", "--out", tmp_path / "b")
    assert r.exit_code == 2 and "changed after sampling" in r.stderr
    assert not (tmp_path / "b").exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]
    # a file a recipe references is gone
    lib.catalog("clothing").write_bytes(lib.catalog("clothing").read_bytes()[:-1])
    t = pq.read_table(tmp_path / "r" / m["shards"][0]["file"])
    (lib.root / t.column("skin_face_albedo")[0].as_py()).unlink()
    with pytest.raises(AssetkitError, match="missing"):
        make_bundle(tmp_path / "r", tmp_path / "b")
    assert not (tmp_path / "b").exists()


def test_verify_errors(tmp_path):
    r = run("verify", tmp_path)
    assert r.exit_code == 2 and "no bundle.json" in r.stderr
    (tmp_path / "bundle.json").write_text(json.dumps({"format": "assetkit-bundle", "schema_version": 9, "files": {}}))
    r = run("verify", tmp_path)
    assert r.exit_code == 2 and "schema version 9" in r.stderr
    (tmp_path / "bundle.json").write_text("[1]")
    with pytest.raises(AssetkitError, match="not an assetkit-bundle"):
        verify_bundle(tmp_path)


BLENDER_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=sys.argv[-1], import_all_materials=True)
    print("NAMES" + json.dumps({"objects": [o.name for o in bpy.data.objects],
                                "materials": [m.name for m in bpy.data.materials]}))
    """
)


def _bpy_missing() -> str | None:
    r = subprocess.run([sys.executable, "-c", "import bpy"], capture_output=True, text=True)
    return None if r.returncode == 0 else f"bpy is not importable in this environment ({r.stderr.strip()[-120:]})"


@pytest.mark.blender
def test_blender_import_shows_asset_names(moved, tmp_path):
    reason = _bpy_missing()
    if reason:
        pytest.skip(reason)
    manifest = read_manifest(moved / "recipes")
    shard = moved / "recipes" / manifest["shards"][0]["usd"]["file"]
    script = tmp_path / "imp.py"
    script.write_text(BLENDER_SCRIPT)
    r = subprocess.run([sys.executable, str(script), str(shard)], capture_output=True, text=True, timeout=300)
    line = next((ln for ln in r.stdout.splitlines() if ln.startswith("NAMES")), None)
    assert line, r.stdout[-2000:] + r.stderr[-2000:]
    names = json.loads(line[5:])
    base = {n.split(".")[0] for n in names["materials"]}  # Blender suffixes repeats (.001)
    table = pq.read_table(moved / "recipes" / manifest["shards"][0]["file"])
    face = table.column("skin_face_texture")[0].as_py().split("/")[1]
    assert f"Face_{face}" in base
    tops = [t for t in table.column("outfit_top").to_pylist() if t]
    assert f"Top_{tops[0].split('/')[1]}" in base
    objects = {n.split(".")[0] for n in names["objects"]}
    hats = [h for h in table.column("outfit_headwear").to_pylist() if h]
    if hats:
        assert f"Headwear_{hats[0].split('/')[1]}" in objects


def test_indexes_a_reader_writes_into_a_bundle_are_not_unlisted_files(moved, tmp_path):
    from assetkit import catalog_index
    from assetkit.clothing.catalog import read_catalog as read_clothing
    from assetkit.hair.catalog import read_catalog as read_hair

    bundle = tmp_path / "b"
    shutil.copytree(moved, bundle)
    lib = Library(bundle)
    for domain in ("clothing", "hair"):
        catalog_index.index_path(lib, domain).unlink(missing_ok=True)
    read_clothing(lib), read_hair(lib)  # what building scenes from the bundle does
    assert catalog_index.index_path(lib, "clothing").is_file() and catalog_index.index_path(lib, "hair").is_file()
    (bundle / "data" / "hair" / "stray.json").write_text("{}")  # the control
    assert verify_bundle(bundle).unlisted == ["data/hair/stray.json"]
