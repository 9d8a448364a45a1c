"""The written catalog layers: zero errors under pxr.UsdValidation and nvidia_usd_validate,
prim names made safe with the original names kept in attributes, source paths relative with
POSIX separators, assetkit metadata (schema version) in every layer."""

from __future__ import annotations

import numpy as np
import pytest

import assetkit
from assetkit import domains as registry
from assetkit import usd
from assetkit.errors import LibraryError, SchemaVersionError
from assetkit.ingest import ingest
from assetkit.library import Library
from assetkit.poses.catalog import read_catalog
from assetkit.schema import CATALOG_SCHEMA_VERSION
from tests.conftest import make_tree, smplh_npz, smplx_npz
from tests.pose_fixtures import livelink_csv, npy_bytes

DOMAINS = tuple(d.name for d in registry.with_catalog())
ROOT_PRIMS = {d.name: d.prim for d in registry.with_catalog()}

AWKWARD = {
    "BML-movi/01/01_01_poses.npz": smplh_npz(seed=1),
    "BML-movi/01/01 01_poses.npz": smplh_npz(seed=2),  # same safe name as the one above
    "BML-movi/01/01.01_poses.npz": smplh_npz(seed=3),
    "BML-movi/9/take_poses.npz": smplh_npz(seed=4),
    "BML-movi/8/take_poses.npz": smplh_npz(seed=5),
    "Ünïcode data/sübject/tänz_stageii.npz": smplx_npz(seed=6),
    "PoseLibraries/x/y_poses.npz": smplh_npz(seed=7),  # a dataset taking the libraries' group name
    "mano/handsOnly_REGISTRATIONS_r_lm___POSES___L.npy": npy_bytes(np.zeros((3, 45))),
    "mano/handsOnly_REGISTRATIONS_r_lm___POSES___R.npy": npy_bytes(np.zeros((3, 45))),
    "faces/take 1.csv": livelink_csv(frames=3),
}


@pytest.fixture(scope="module")
def awkward_lib(tmp_path_factory) -> Library:
    tmp = tmp_path_factory.mktemp("usd")
    src = make_tree(tmp / "src", AWKWARD)
    lib = Library(tmp / "lib")
    report = ingest(lib, [src])
    assert report.counts == {"ingested": len(AWKWARD)}, report.outcomes
    return lib


def _layers(lib: Library):
    return [lib.root_layer, *(lib.catalog(d) for d in DOMAINS)]


def _errors(findings):
    return [f for f in findings if f.severity == "error"]


def test_nvidia_validator_is_installed():
    assert usd.nvidia_available()


@pytest.mark.parametrize("domain", DOMAINS)
def test_domain_layers_validate_without_errors_or_warnings(awkward_lib, domain):
    findings = usd.validate_usd(awkward_lib.catalog(domain))
    assert [f for f in findings if f.severity in ("error", "warning")] == []


def test_root_layer_validates_without_errors_or_warnings(awkward_lib):
    findings = usd.validate_usd(awkward_lib.root_layer)
    assert [f for f in findings if f.severity in ("error", "warning")] == []


def test_validators_do_report_errors():
    # the check above means something: a layer with a real problem is reported by both tools
    import tempfile
    from pathlib import Path

    from pxr import Sdf

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bad.usda"
        layer = Sdf.Layer.CreateNew(str(path))
        prim = Sdf.PrimSpec(layer, "A", Sdf.SpecifierDef, "Xform")
        Sdf.PrimSpec(prim, "Mesh", Sdf.SpecifierDef, "Mesh")
        layer.Save()
        findings = usd.validate_usd(path)
        assert {f.validator for f in findings} == {"usd", "nvidia"}


def test_default_library_layers_validate(default_lib):
    for path in _layers(default_lib):
        assert [f for f in usd.validate_usd(path) if f.severity in ("error", "warning")] == [], path


def test_prim_names_are_safe_and_originals_kept(awkward_lib):
    from pxr import Sdf

    cat = read_catalog(awkward_lib)
    paths = {e.sequence_id: e.prim_path for e in cat.sequences.values()}
    # three names that make the same safe name: the first in sorted order keeps it, the
    # others get a suffix from a hash of their id (deterministic)
    same = ["BML-movi/01/01 01_poses", "BML-movi/01/01.01_poses", "BML-movi/01/01_01_poses"]
    assert paths[same[0]] == "/Library/Poses/BML_movi/_01/_01_01_poses"
    for sid in same[1:]:
        assert paths[sid].startswith("/Library/Poses/BML_movi/_01/_01_01_poses_") and len(paths[sid]) == 49
    assert paths["BML-movi/9/take_poses"] == "/Library/Poses/BML_movi/_9/take_poses"
    assert paths["BML-movi/8/take_poses"] == "/Library/Poses/BML_movi/_8/take_poses"
    assert len(set(paths.values())) == len(paths)  # collisions got a hash suffix
    for e in cat.sequences.values():
        for part in e.prim_path.split("/")[1:]:
            assert Sdf.Path.IsValidIdentifier(part), e.prim_path
    u = cat.sequences["Ünïcode data/sübject/tänz_stageii"]
    assert (u.dataset, u.subject, u.name) == ("Ünïcode data", "sübject", "tänz_stageii")
    assert u.prim_path.isascii()
    # a dataset called PoseLibraries keeps its name; the libraries group moves aside
    assert paths["PoseLibraries/x/y_poses"] == "/Library/Poses/PoseLibraries/x/y_poses"
    libs = read_catalog(awkward_lib).libraries
    assert all(e.prim_path.startswith("/Library/Poses/PoseLibraries_") for e in libs.values())
    assert libs["faces/take 1"].prim_path.endswith("/Expressions/take_1")


def test_source_paths_are_relative_posix(awkward_lib):
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(awkward_lib.catalog("poses")))
    cat = read_catalog(awkward_lib)
    expected = {k.rsplit(".", 1)[0] for k in AWKWARD}
    got = {e.source_file.rsplit(".", 1)[0] for e in [*cat.sequences.values(), *cat.libraries.values()]}
    assert got == expected
    for e in [*cat.sequences.values(), *cat.libraries.values()]:
        assert not e.source_file.startswith("/") and "\\" not in e.source_file
        info = layer.GetPrimAtPath(e.prim_path).assetInfo
        assert info["identifier"] == e.source_file and info["version"] == e.source_sha256
        assert e.source_sha256.startswith("sha256:") and len(e.source_sha256) == 71


def test_layer_metadata(awkward_lib):
    from pxr import Sdf

    for path in _layers(awkward_lib):
        layer = Sdf.Layer.OpenAsAnonymous(str(path))
        meta = dict(layer.customLayerData)["assetkit"]
        domain = path.stem
        assert meta == {"schemaVersion": CATALOG_SCHEMA_VERSION, "version": assetkit.__version__, "domain": domain}
        assert layer.pseudoRoot.GetInfo("metersPerUnit") == 1.0 and layer.pseudoRoot.GetInfo("upAxis") == "Y"
        assert layer.defaultPrim == "Library" and [p.name for p in layer.rootPrims] == ["Library"]
        if domain != "library":
            assert usd.domain_root(layer, ROOT_PRIMS[domain]) is not None
    root = Sdf.Layer.OpenAsAnonymous(str(awkward_lib.root_layer))
    assert list(root.subLayerPaths) == [f"./{d}.usda" for d in DOMAINS]


def test_composed_stage_and_attribute_types(awkward_lib):
    from pxr import Usd

    stage = Usd.Stage.Open(str(awkward_lib.root_layer))
    prim = stage.GetPrimAtPath("/Library/Poses/BML_movi/_01/_01_01_poses")
    assert prim.IsValid() and Usd.ModelAPI(prim).GetKind() == "component"
    assert Usd.ModelAPI(stage.GetPrimAtPath("/Library/Poses")).GetKind() == "group"
    assert Usd.ModelAPI(stage.GetPrimAtPath("/Library")).GetKind() == "assembly"
    types = {a.GetName(): str(a.GetTypeName()) for a in prim.GetAttributes()}
    assert types["assetkit:frameCount"] == "int" and types["assetkit:store:start"] == "int64"
    assert types["assetkit:betas"] == "float[]" and types["assetkit:handsCaptured"] == "bool"
    assert types["assetkit:sourceFps"] == "double" and types["assetkit:gender"] == "token"
    assert all(a.IsCustom() for a in prim.GetAttributes() if a.GetName().startswith("assetkit:"))
    assert prim.GetAttribute("assetkit:subject").Get() == "01"


def test_catalog_round_trip(tmp_path):
    src = make_tree(tmp_path / "src", {"D/S/a_poses.npz": smplh_npz(), "D/S/b_stageii.npz": smplx_npz()})
    lib = Library(tmp_path / "lib")
    ingest(lib, [src])
    first = read_catalog(lib)
    from assetkit.poses.catalog import write_catalog

    write_catalog(lib, first)
    cached = read_catalog(lib)
    for cache in lib.domain_data("poses").glob("catalog-index*"):
        cache.unlink()  # parse the USD layer itself, not the JSON index
    again = read_catalog(lib)
    assert again.sequences == first.sequences == cached.sequences
    assert again.libraries == first.libraries == cached.libraries


def test_open_layer_checks_schema_version(tmp_path):
    from pxr import Sdf

    good = tmp_path / "v1.usda"
    layer, _ = usd.new_layer("poses", "Poses")
    usd.save_layer(layer, good)
    assert usd.open_layer(good) is not None
    future = tmp_path / "v99.usda"
    layer.customLayerData = {"assetkit": {"schemaVersion": 99, "version": "9", "domain": "poses"}}
    usd.save_layer(layer, future)
    with pytest.raises(SchemaVersionError, match="schema version 99"):
        usd.open_layer(future)
    foreign = tmp_path / "foreign.usda"
    Sdf.Layer.CreateNew(str(foreign)).Save()
    with pytest.raises(SchemaVersionError, match="carries no assetkit schema version"):
        usd.open_layer(foreign)
    garbage = tmp_path / "garbage.usda"
    garbage.write_text("#usda 1.0\n(\n def oops {{{\n")
    with pytest.raises(LibraryError, match="does not parse as USD"):
        usd.open_layer(garbage)
    with pytest.raises(LibraryError, match="catalog layer is missing"):
        usd.open_layer(tmp_path / "absent.usda")


def test_make_prim_name():
    assert usd.make_prim_name("01_01") == "_01_01"
    assert usd.make_prim_name("9") == "_9"
    assert usd.make_prim_name("a-b c") == "a_b_c"
    assert usd.make_prim_name("") == "_"
    assert usd.make_prim_name("Walk") == "Walk"


# --- property: any names survive the catalog, as safe unique prims ---------------------------
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

NAME = st.text(st.characters(blacklist_categories=("Cs", "Cc")), min_size=1, max_size=10)


def _entry(dataset: str, subject: str, name: str, i: int):
    from assetkit.poses.catalog import SequenceEntry
    from assetkit.poses.store import StoredRange

    sid = "/".join(p for p in (dataset, subject, name) if p)
    return SequenceEntry(
        sequence_id=sid,
        dataset=dataset,
        subject=subject,
        name=name,
        source_file=f"{sid}.npz",
        source_sha256="sha256:" + f"{i:064x}",
        source_kind="amass-smplh",
        surface_model="smplh",
        source_fps=59.94,
        fps_origin="file",
        stored_fps=30.0,
        frame_count=10 + i,
        source_frame_count=20 + 2 * i,
        duration=0.5 * i,
        gender="female",
        gender_origin="file",
        betas=[0.25, -1.5],
        hands_captured=bool(i % 2),
        left_hand_captured=bool(i % 2),
        right_hand_captured=True,
        store=StoredRange("seg-000001", 100 * i, 10 + i),
    )


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    names=st.lists(
        st.tuples(NAME, st.text(st.characters(blacklist_categories=("Cs", "Cc")), max_size=6), NAME),
        min_size=1,
        max_size=6,
        unique_by=lambda t: "/".join(p for p in t if p),
    )
)
def test_any_names_round_trip_through_the_catalog(names):
    import tempfile
    from pathlib import Path

    from pxr import Sdf

    from assetkit.poses.catalog import PoseCatalog, write_catalog

    cat = PoseCatalog()
    for i, (d, s, n) in enumerate(names):
        e = _entry(d, s, n, i)
        cat.sequences[e.sequence_id] = e
    with tempfile.TemporaryDirectory() as tmp:
        lib = Library(Path(tmp))
        lib.catalogs_dir.mkdir()
        write_catalog(lib, cat)
        for cache in lib.domain_data("poses").glob("catalog-index*"):
            cache.unlink()  # read the USD layer itself, not the JSON index
        back = read_catalog(lib)
    assert {k: {**vars(e), "prim_path": ""} for k, e in back.sequences.items()} == {
        k: {**vars(e), "prim_path": ""} for k, e in cat.sequences.items()
    }
    paths = [e.prim_path for e in back.sequences.values()]
    assert len(set(paths)) == len(paths)
    for p in paths:
        assert p.startswith("/Library/Poses/") and all(Sdf.Path.IsValidIdentifier(part) for part in p.split("/")[1:])
