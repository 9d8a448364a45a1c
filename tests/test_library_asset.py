"""``library.usda`` is one composed asset: referenced into another stage it brings every domain
under its default prim, and libraries of the older catalog schema (domain roots beside
``/Library``) are refused with how to migrate them, and migrated in place by the next ingest."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from assetkit import domains as registry
from assetkit import usd
from assetkit.cli import app
from assetkit.errors import SchemaVersionError
from assetkit.ingest import ingest
from assetkit.library import Library
from assetkit.schema import CATALOG_SCHEMA_VERSION

DOMAINS = tuple(d.name for d in registry.with_catalog())
ROOT_PRIMS = {d.name: d.prim for d in registry.with_catalog()}


def _count(stage_prim) -> int:
    from pxr import Usd

    return sum(1 for _ in Usd.PrimRange(stage_prim)) - 1  # descendants, the prim itself excluded


def _domain_counts(lib: Library) -> dict[str, int]:
    """Prims under each domain root in the domain's own layer (the reference value)."""
    from pxr import Usd

    out = {}
    for domain in DOMAINS:
        stage = Usd.Stage.Open(str(lib.catalog(domain)))  # payloads (accessory meshes) loaded too
        out[ROOT_PRIMS[domain]] = _count(stage.GetPrimAtPath(f"/Library/{ROOT_PRIMS[domain]}"))
    return out


def test_referencing_library_usda_brings_every_domain(default_lib):
    from pxr import Sdf, Usd

    stage = Usd.Stage.CreateInMemory()
    scene = stage.DefinePrim("/Scene/Assets", "Scope")
    scene.GetReferences().AddReference(str(default_lib.root_layer))  # no prim path: the default prim
    counts = {c.GetName(): _count(c) for c in scene.GetChildren()}
    assert set(counts) == set(ROOT_PRIMS.values())
    expected = _domain_counts(default_lib)
    assert counts == expected
    # every domain has content (the default library has all three), and by hand: the default
    # library's textures are 20 face + 41 body sets of 3-4 shaders each, far more than 61 prims
    assert all(n > 0 for n in counts.values())
    materials = [
        p for p in Usd.PrimRange(stage.GetPrimAtPath("/Scene/Assets/Textures")) if p.GetTypeName() == "Material"
    ]
    from assetkit.textures.catalog import read_catalog

    assert len(materials) == len(read_catalog(default_lib).entries)
    # shader connections were remapped into the referencing namespace
    mat = materials[0]
    from pxr import UsdShade

    source = UsdShade.Material(mat).GetSurfaceOutput().GetConnectedSources()[0][0].source.GetPath()
    assert source.HasPrefix(Sdf.Path("/Scene/Assets/Textures"))


def test_every_layer_is_rooted_at_library(default_lib):
    from pxr import Sdf

    for path in [default_lib.root_layer, *(default_lib.catalog(d) for d in DOMAINS)]:
        layer = Sdf.Layer.OpenAsAnonymous(str(path))
        assert layer.defaultPrim == usd.LIBRARY_PRIM and [p.name for p in layer.rootPrims] == [usd.LIBRARY_PRIM]
        assert dict(layer.customLayerData)["assetkit"]["schemaVersion"] == CATALOG_SCHEMA_VERSION


def _downgrade(lib: Library) -> None:
    """Rewrite ``lib``'s layers in the schema-1 layout: each domain root at the top of its layer
    (kind assembly, the default prim), ``schemaVersion`` 1; what assetkit 0.1 wrote."""
    from pxr import Sdf

    for domain in DOMAINS:
        path = lib.catalog(domain)
        cur = Sdf.Layer.OpenAsAnonymous(str(path))
        old = Sdf.Layer.CreateAnonymous("old.usda")
        old.pseudoRoot.SetInfo("metersPerUnit", 1.0)
        old.pseudoRoot.SetInfo("upAxis", "Y")
        prim = ROOT_PRIMS[domain]
        assert Sdf.CopySpec(cur, f"/Library/{prim}", old, f"/{prim}")
        old.GetPrimAtPath(f"/{prim}").SetInfo("kind", "assembly")
        old.defaultPrim = prim
        old.customLayerData = {"assetkit": {"schemaVersion": 1, "version": "0.1.0", "domain": domain}}
        old.Export(str(path))
    root = Sdf.Layer.OpenAsAnonymous(str(lib.root_layer))
    root.customLayerData = {"assetkit": {"schemaVersion": 1, "version": "0.1.0", "domain": "library"}}
    root.Export(str(lib.root_layer))


@pytest.fixture()
def old_lib(default_lib, tmp_path) -> Library:
    dest = tmp_path / "old"
    shutil.copytree(default_lib.root, dest)
    lib = Library(dest)
    _downgrade(lib)
    return lib


def test_old_library_is_refused_with_how_to_migrate(old_lib):
    from assetkit.textures.catalog import read_catalog

    with pytest.raises(SchemaVersionError) as info:
        read_catalog(old_lib)
    text = str(info.value)
    assert "schema version 1" in text and "textures.usda" in text
    assert f"assetkit ingest --library {old_lib.root}" in text
    r = CliRunner().invoke(app, ["info", "--library", str(old_lib.root)])
    assert r.exit_code != 0 and "assetkit ingest --library" in r.output


def test_next_ingest_migrates_in_place(old_lib, default_lib):
    r = CliRunner().invoke(app, ["ingest", "--library", str(old_lib.root)])
    assert r.exit_code == 0, r.output
    for path in [old_lib.root_layer, *(old_lib.catalog(d) for d in DOMAINS)]:
        # the migration of the downgraded layers gives back the current layers byte for byte
        assert path.read_bytes() == (default_lib.catalogs_dir / path.name).read_bytes(), path.name
    assert _domain_counts(old_lib) == _domain_counts(default_lib)
    r = CliRunner().invoke(app, ["info", "--library", str(old_lib.root)])
    assert r.exit_code == 0, r.output
    # migrating again changes nothing
    before = {p.name: p.read_bytes() for p in old_lib.catalogs_dir.glob("*.usda")}
    ingest(old_lib, [])
    assert {p.name: p.read_bytes() for p in old_lib.catalogs_dir.glob("*.usda")} == before


def test_ingest_with_sources_migrates_first(old_lib, tmp_path):
    from tests.conftest import make_tree, smplh_npz

    src = make_tree(tmp_path / "src", {"NewSet/S1/walk_poses.npz": smplh_npz(frames=12)})
    report = ingest(old_lib, [src])
    assert report.ok, report.outcomes
    from assetkit.poses.catalog import read_catalog

    cat = read_catalog(old_lib)
    assert "NewSet/S1/walk_poses" in cat.sequences
    assert all(e.prim_path.startswith("/Library/Poses/") for e in cat.sequences.values())


def test_migration_refuses_unknown_versions(tmp_path: Path):
    layer, _ = usd.new_domain_layer("poses", "Poses")
    layer.customLayerData = {"assetkit": {"schemaVersion": 99, "version": "9", "domain": "poses"}}
    path = tmp_path / "poses.usda"
    usd.save_layer(layer, path)
    before = path.read_bytes()
    with pytest.raises(SchemaVersionError, match="schema version 99"):
        usd.migrate_catalog_layer(path, "Poses")
    assert path.read_bytes() == before
