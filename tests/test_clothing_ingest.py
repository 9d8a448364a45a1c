"""Clothing ingest end to end: root recognition, good and bad assets in one run, stored
copies with hashes, unchanged / changed / changed-to-bad re-ingest, the USD catalog
(UsdPreviewSurface wiring, payloads, zero validation findings) and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.clothing.catalog import read_catalog
from assetkit.clothing.ingest import claims_directory
from assetkit.hashing import sha256_file
from assetkit.ingest import IngestOptions, ingest
from assetkit.library import Library
from assetkit.usd import validate_usd
from tests.clothing_fixtures import (
    accessory_sidecar,
    box,
    garment_sidecar,
    good_maps,
    good_root,
    make_accessory,
    make_garment,
    obj_text,
    region,
)
from tests.conftest import make_tree, smplh_npz


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """One library from a root with 4 good and 8 bad assets (shared: ingest is the slow part)."""
    base = tmp_path_factory.mktemp("clothing")
    root = good_root(base / "src")
    make_garment(root, "top", "unknown_key", sidecar=garment_sidecar("top", "unknown_key", colour="red"))
    make_garment(root, "top", "no_normal", drop=("normal",))
    make_garment(root, "top", "sizes", maps={"metallic": np.zeros((128, 128), np.uint8)})
    make_garment(root, "top", "garbage", maps={"albedo": b"not an image"})
    make_garment(root, "scarf", "wool", sidecar=garment_sidecar("scarf", "wool"))
    make_garment(
        root,
        "top",
        "extra_channels",
        maps={"roughness": np.random.default_rng(0).integers(0, 255, (64, 64, 3)).astype(np.uint8)},
    )
    make_accessory(root, "glasses", "empty", mesh="# no vertices\n", sidecar=accessory_sidecar("glasses", "empty"))
    (root / "facewear" / "no_sidecar").mkdir(parents=True)
    (root / "facewear" / "no_sidecar" / "mesh.obj").write_text(obj_text(*box()))
    lib = Library(base / "lib")
    report = ingest(lib, [root], IngestOptions())
    return lib, root, report


def test_claims_directory(tmp_path):
    assert claims_directory(good_root(tmp_path / "c"))
    make_tree(tmp_path / "tex", {"face/a/asset.json": "{}", "body/b/asset.json": "{}"})
    assert not claims_directory(tmp_path / "tex")
    make_tree(tmp_path / "amass", {"DS/S1/a_poses.npz": smplh_npz(frames=5)})
    assert not claims_directory(tmp_path / "amass")
    (tmp_path / "empty").mkdir()
    assert not claims_directory(tmp_path / "empty") and not claims_directory(tmp_path / "missing")


def test_good_ingested_bad_rejected_with_reasons(built):
    lib, root, report = built
    by_id = {o.asset_id: o for o in report.outcomes}
    assert {k for k, o in by_id.items() if o.status == "ingested"} == {
        "top/shirt",
        "bottom/jeans",
        "gloves/pair",
        "headwear/cap",
    }
    expect = {
        "top/unknown_key": ("BadSidecar", "unknown key 'colour'"),
        "top/no_normal": ("BadImage", "required normal map is missing"),
        "top/sizes": ("BadImage", "maps differ in resolution"),
        "top/garbage": ("BadImage", "albedo.png: albedo map cannot be read"),
        "scarf/wool": ("BadSidecar", "unknown category 'scarf'"),
        "top/extra_channels": ("BadImage", "roughness map has 3 different channels"),
        "glasses/empty": ("BadMesh", "mesh does not load"),
        "facewear/no_sidecar": ("BadSidecar", "no asset.json"),
    }
    for asset_id, (error, text) in expect.items():
        o = by_id[asset_id]
        assert o.status == "rejected" and o.error == error and text in o.message, (asset_id, o)
        assert o.path == str(root / asset_id)
    assert set(read_catalog(lib).entries) == {"top/shirt", "bottom/jeans", "gloves/pair", "headwear/cap"}


def test_stored_copies_and_hashes(built):
    lib, root, _ = built
    cat = read_catalog(lib)
    shirt = cat.entries["top/shirt"]
    assert shirt.data_dir.startswith("data/clothing/top/shirt/")
    for rel, sha in shirt.files.items():
        assert sha256_file(lib.root / rel) == sha, rel
    assert sha256_file(lib.root / shirt.maps["albedo"]) == sha256_file(root / "top/shirt/albedo.png")
    cov = np.load(lib.root / shirt.coverage, allow_pickle=False)
    assert cov.shape == (64, 64) and cov[:32, :32].min() == 255 and shirt.covered_share == 0.25
    cap = cat.entries["headwear/cap"]
    assert cap.mesh_stats["vertices"] == 8 and cap.mesh_stats["size_m"] == pytest.approx(0.2)
    assert (lib.root / cap.payload).is_file() and cap.payload in cap.files
    gloves = cat.entries["gloves/pair"]
    assert gloves.maps["normal"].endswith("/normal_opengl.png")  # DirectX converted for USD


def test_catalog_validates_with_zero_findings(built):
    lib, _, _ = built
    assert validate_usd(lib.catalog("clothing")) == []
    cat = read_catalog(lib)
    assert validate_usd(lib.root / cat.entries["headwear/cap"].payload) == []


def test_catalog_wiring(built):
    from pxr import Gf, Usd, UsdGeom, UsdShade

    lib, _, _ = built
    stage = Usd.Stage.Open(str(lib.catalog("clothing")))
    mat = UsdShade.Material(stage.GetPrimAtPath("/Library/Clothing/Garments/top/shirt/Material"))
    surface = mat.ComputeSurfaceSource()[0]
    assert surface.GetIdAttr().Get() == "UsdPreviewSurface"
    sources = {
        i.GetBaseName(): i.GetConnectedSources()[0][0].source.GetPrim().GetName()
        for i in surface.GetInputs()
        if i.HasConnectedSource()
    }
    assert sources == {
        "diffuseColor": "AlbedoTexture",
        "normal": "NormalTexture",
        "roughness": "RoughnessTexture",
        "metallic": "MetallicTexture",
        "displacement": "DisplacementTexture",
    }
    disp = UsdShade.Shader(stage.GetPrimAtPath("/Library/Clothing/Garments/top/shirt/Material/DisplacementTexture"))
    # (d - 0.5) * 0.01 m  ==  d * 0.01 - 0.005
    assert disp.GetInput("scale").Get() == Gf.Vec4f(0.01, 0.01, 0.01, 1)
    assert disp.GetInput("bias").Get() == Gf.Vec4f(-0.005, -0.005, -0.005, 0)
    albedo = UsdShade.Shader(stage.GetPrimAtPath("/Library/Clothing/Garments/top/shirt/Material/AlbedoTexture"))
    rough = UsdShade.Shader(stage.GetPrimAtPath("/Library/Clothing/Garments/top/shirt/Material/RoughnessTexture"))
    assert albedo.GetInput("sourceColorSpace").Get() == "sRGB" and rough.GetInput("sourceColorSpace").Get() == "raw"
    cap = stage.GetPrimAtPath("/Library/Clothing/Accessories/headwear/cap")
    assert cap.HasAuthoredPayloads() and cap.GetAttribute("assetkit:parentJoint").Get() == "head"
    m = UsdGeom.Xformable(cap).GetLocalTransformation()
    assert m.ExtractTranslation() == Gf.Vec3d(0, 0.17, 0.01)
    cap.Load()
    geom = stage.GetPrimAtPath("/Library/Clothing/Accessories/headwear/cap/Headwear_cap")  # named for Blender
    assert geom.IsA(UsdGeom.Mesh) and len(UsdGeom.Mesh(geom).GetPointsAttr().Get()) == 8
    shirt = stage.GetPrimAtPath("/Library/Clothing/Garments/top/shirt")
    assert shirt.GetAttribute("assetkit:sidecar:layer").Get() == 1
    assert shirt.GetAttribute("assetkit:check:coveredShare").Get() == 0.25


def test_reingest_unchanged_changed_and_changed_to_bad(tmp_path):
    root = good_root(tmp_path / "src")
    lib = Library(tmp_path / "lib")
    ingest(lib, [root], IngestOptions())
    before = lib.catalog("clothing").read_bytes()
    again = ingest(lib, [root], IngestOptions())
    assert again.counts == {"unchanged": 4}
    assert lib.catalog("clothing").read_bytes() == before
    old = read_catalog(lib).entries["top/shirt"]
    make_garment(root, "top", "shirt", maps={"roughness": np.full((64, 64), 40, np.uint8)})
    changed = ingest(lib, [root], IngestOptions())
    assert changed.counts == {"ingested": 1, "unchanged": 3}
    new = read_catalog(lib).entries["top/shirt"]
    assert new.data_dir != old.data_dir and (lib.root / new.data_dir).is_dir()
    assert not (lib.root / old.data_dir).exists()  # unreferenced version folder collected
    make_garment(root, "top", "shirt", maps={"normal": np.zeros((64, 64, 3), np.uint8)})
    bad = ingest(lib, [root], IngestOptions())
    o = next(o for o in bad.outcomes if o.asset_id == "top/shirt")
    assert o.status == "rejected" and o.message.endswith("the catalogued version is kept")
    assert read_catalog(lib).entries["top/shirt"].source_sha256 == new.source_sha256
    assert (lib.root / new.data_dir).is_dir()


def test_duplicate_ids_across_roots(tmp_path):
    a = make_garment(tmp_path / "a", "top", "shirt").parent.parent
    b = make_garment(tmp_path / "b", "top", "shirt").parent.parent
    report = ingest(Library(tmp_path / "lib"), [a, b], IngestOptions())
    assert [o.status for o in report.outcomes] == ["ingested", "rejected"]
    assert report.outcomes[1].error == "DuplicateAsset"


def test_warnings_are_recorded(tmp_path):
    disp8 = np.where(region(), 204, 128).astype(np.uint8)
    root = tmp_path / "src"
    make_garment(root, "top", "shirt", maps={"displacement": disp8})
    make_accessory(
        root,
        "glasses",
        "g",
        mesh=obj_text(*box((0.12, 0.04, 0.03)), normals=False),
        sidecar=accessory_sidecar("glasses", "g"),
    )
    lib = Library(tmp_path / "lib")
    report = ingest(lib, [root], IngestOptions())
    assert report.counts == {"ingested": 2}
    cat = read_catalog(lib)
    assert any("8-bit" in w for w in cat.entries["top/shirt"].warnings)
    assert any("no normals" in w for w in cat.entries["glasses/g"].warnings)
    assert "1 warning(s)" in report.outcomes[0].message


def test_stray_files_are_ignored(tmp_path):
    root = good_root(tmp_path / "src")
    (root / "README.txt").write_text("hi")
    (root / "top" / "notes.txt").write_text("hi")
    report = ingest(Library(tmp_path / "lib"), [root], IngestOptions())
    ignored = {o.path.rsplit("/", 1)[1] for o in report.outcomes if o.status == "ignored"}
    assert ignored == {"README.txt", "notes.txt"} and report.ok


def test_found_inside_a_parent_folder_next_to_poses(tmp_path):
    good_root(tmp_path / "all" / "clothing")
    make_tree(tmp_path / "all" / "amass", {"DS/S1/a_poses.npz": smplh_npz(frames=20)})
    lib = Library(tmp_path / "lib")
    report = ingest(lib, [tmp_path / "all"], IngestOptions())
    assert report.counts == {"ingested": 5}
    assert len(read_catalog(lib).entries) == 4


def test_cli_ingest_reports_rejections(tmp_path):
    root = good_root(tmp_path / "src")
    make_garment(root, "top", "bad", sidecar=garment_sidecar("top", "bad", layer="x"))
    result = CliRunner().invoke(app, ["ingest", str(root), "-L", str(tmp_path / "lib")])
    assert result.exit_code == 1
    assert f"rejected: {root / 'top' / 'bad'}: " in result.stderr and "'layer' must be an integer" in result.stderr
    assert "4 ingested, 0 unchanged, 1 rejected" in result.stdout
    info = CliRunner().invoke(app, ["info", "-L", str(tmp_path / "lib"), "--json"])
    assert info.exit_code == 0
    # gloves/pair covers the shirt's texels on the same layer: one conflicting pair
    assert json.loads(info.stdout)["clothing"] == {
        "garments": 3,
        "accessories": 1,
        "one_pieces": 0,
        "with_warnings": 0,
        "categories": {"top": 1, "bottom": 1, "gloves": 1, "headwear": 1},
        "conflicting_pairs": 1,
    }


def test_good_maps_helper_is_valid():
    assert set(good_maps()) == {"albedo", "displacement", "normal", "roughness", "metallic"}


def test_a_category_folder_or_one_asset_folder_can_be_ingested(tmp_path):
    root = good_root(tmp_path / "src")
    assert claims_directory(root / "top") and claims_directory(root / "headwear" / "cap")
    assert not claims_directory(root / "top" / "shirt" / "albedo.png")
    lib = Library(tmp_path / "lib")
    r1 = ingest(lib, [root / "top"], IngestOptions())
    r2 = ingest(lib, [root / "headwear" / "cap"], IngestOptions())
    assert [(o.status, o.asset_id) for o in r1.outcomes + r2.outcomes] == [
        ("ingested", "top/shirt"),
        ("ingested", "headwear/cap"),
    ]
    assert ingest(lib, [root], IngestOptions()).counts == {"ingested": 2, "unchanged": 2}


def test_qa_rechecks_catalogued_clothing(tmp_path):
    """QA re-checks what clothing ingest stored: hashes (integrity rules), then the same map and
    mesh checks on the stored copies (clothing.checks), which cannot check a tampered asset."""
    from assetkit.qa import run_qa

    lib = Library(tmp_path / "lib")
    ingest(lib, [good_root(tmp_path / "src")], IngestOptions())
    clean = run_qa(lib, rules=["integrity.present", "integrity.sha256", "clothing"])
    assert [f for f in clean.findings if f.catalog == "clothing" and f.severity == "error"] == []
    cat = read_catalog(lib)
    shirt, cap = cat.entries["top/shirt"], cat.entries["headwear/cap"]
    (lib.root / shirt.maps["roughness"]).write_bytes(b"tampered")
    (lib.root / cap.payload).unlink()
    report = run_qa(lib, rules=["integrity.present", "integrity.sha256", "clothing"])
    bad = {(f.rule, f.asset): f for f in report.findings if f.catalog == "clothing"}
    changed = bad[("integrity.sha256", "top/shirt")]
    assert changed.outcome == "failed" and "content changed since ingest" in changed.message
    assert changed.file == shirt.maps["roughness"]
    assert bad[("integrity.present", "headwear/cap")].file == cap.payload
    for asset in ("top/shirt", "headwear/cap"):
        assert bad[("clothing.checks", asset)].outcome == "could-not-check"
    assert ("clothing.checks", "bottom/jeans") not in bad  # the untouched assets pass again


def test_a_failed_catalog_write_leaves_the_catalog_and_collects_orphans(tmp_path, monkeypatch):
    import assetkit.clothing.ingest as ci

    root = good_root(tmp_path / "src")
    lib = Library(tmp_path / "lib")
    ingest(lib, [root], IngestOptions())
    before = lib.catalog("clothing").read_bytes()
    make_garment(root, "top", "shirt", maps={"roughness": np.full((64, 64), 10, np.uint8)})

    def boom(*a, **k):
        raise KeyboardInterrupt  # as if the process were killed while writing the catalog

    monkeypatch.setattr(ci, "write_catalog", boom)
    with pytest.raises(KeyboardInterrupt):
        ingest(lib, [root], IngestOptions())
    assert lib.catalog("clothing").read_bytes() == before
    versions = lambda: sorted(p.name for p in (lib.root / "data/clothing/top/shirt").iterdir())  # noqa: E731
    assert len(versions()) == 2  # the new copy was written first, the catalog never pointed to it
    monkeypatch.undo()
    ci.garbage_collect(lib, {e.data_dir for e in read_catalog(lib).entries.values()})  # what every ingest ends with
    assert len(versions()) == 1 and read_catalog(lib).entries["top/shirt"].data_dir.endswith(versions()[0])
    assert not list((lib.root / "data/clothing/top/shirt").glob(".tmp-*"))


def test_names_that_make_the_same_prim_name(tmp_path):
    root = tmp_path / "src"
    for name in ("a-b", "a_b", "1st"):
        make_garment(root, "top", name, sidecar=garment_sidecar("top", name))
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [root], IngestOptions()).counts == {"ingested": 3}
    cat = read_catalog(lib)
    paths = {e.prim_path for e in cat.entries.values()}
    assert len(paths) == 3 and "/Library/Clothing/Garments/top/a_b" in paths
    assert {e.sidecar.name for e in cat.entries.values()} == {"a-b", "a_b", "1st"}
    assert [f for f in validate_usd(lib.catalog("clothing")) if f.severity == "error"] == []


def test_a_file_changing_during_ingest_is_rejected(tmp_path, monkeypatch):
    import assetkit.clothing.ingest as ci

    root = good_root(tmp_path / "src")
    real = ci.source_hash

    def hash_then_edit(folder, files):
        out = real(folder, files)
        if folder.name == "shirt":  # edited after hashing, before the copy
            (folder / "metallic.png").write_bytes((folder / "roughness.png").read_bytes())
        return out

    monkeypatch.setattr(ci, "source_hash", hash_then_edit)
    lib = Library(tmp_path / "lib")
    report = ingest(lib, [root], IngestOptions())
    o = next(o for o in report.outcomes if o.asset_id == "top/shirt")
    assert o.status == "rejected" and "metallic.png changed while being ingested" in o.message
    assert "top/shirt" not in read_catalog(lib).entries and not (lib.root / "data/clothing/top/shirt").exists()
