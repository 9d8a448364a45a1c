"""Pose data that holds on real libraries: slower sources keep each frame once, old MoSh gender
from the template model, MoSh++ pickles with their OmegaConf configuration, 300-beta MoSh
files, motion files without poses, a missing ingest path, USD findings that name their site."""

from __future__ import annotations

import contextlib
import json
import pickle
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.errors import BadArgument, BadShape, MissingKey, UnknownGender, UnsafePickle
from assetkit.ingest import IngestOptions, ingest
from assetkit.library import Library
from assetkit.poses.catalog import USD_BETAS, read_catalog
from assetkit.poses.frames import FrameIndex
from assetkit.poses.readers import gender_from_model_path, read_source
from tests.conftest import make_tree, smplh_npz
from tests.pose_fixtures import mosh_legacy, mosh_stageii, npz_bytes, py2_pickle


def run(args):
    return CliRunner().invoke(app, [str(a) for a in args])


def read(name: str, data: bytes, **kw):
    return read_source(Path("/virtual") / name, data, **kw)


# --- sources slower than --fps ------------------------------------------------------------
def test_slower_source_keeps_each_frame_once(tmp_path):
    src = make_tree(tmp_path / "src", {"DS/S1/film_poses.npz": npz_bytes(smplh_npz(frames=100, fps=24.0))})
    make_tree(src, {"DS/S1/fast_poses.npz": npz_bytes(smplh_npz(frames=121, fps=60.0, seed=2))})
    lib = Library(tmp_path / "lib")
    report = ingest(lib, [src], IngestOptions(fps=30.0))
    assert report.ok, report.rejected
    film = next(o for o in report.outcomes if o.path.endswith("film_poses.npz"))
    assert "100 at 24 fps" in film.message and "each frame once" in film.message
    seqs = read_catalog(lib).sequences
    e = seqs["DS/S1/film_poses"]
    assert (e.stored_fps, e.target_fps, e.frame_count, e.source_frame_count) == (24.0, 30.0, 100, 100)
    idx = FrameIndex.open(lib)
    rows = np.arange(idx.offsets[1], idx.offsets[2])  # "fast" sorts before "film"
    np.testing.assert_array_equal(idx.gather("source_frame", rows), np.arange(100))  # no source frame twice
    np.testing.assert_allclose(idx.gather("time", rows), np.arange(100) / 24.0)
    fast = seqs["DS/S1/fast_poses"]
    assert (fast.stored_fps, fast.frame_count) == (30.0, 61)  # faster sources are still resampled
    # unchanged on a second run (the stored rate differs from --fps, the rate asked for does not)
    again = ingest(lib, [src], IngestOptions(fps=30.0))
    assert again.counts == {"unchanged": 2}


def test_qa_warns_about_slower_sources(tmp_path):
    from assetkit.qa.run import run_qa

    src = make_tree(tmp_path / "src", {"DS/S1/film_poses.npz": npz_bytes(smplh_npz(frames=100, fps=24.0))})
    make_tree(src, {"DS/S1/ok_poses.npz": npz_bytes(smplh_npz(frames=100, fps=60.0))})
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [src], IngestOptions(fps=30.0)).ok
    report = run_qa(lib, rules=["poses.frame-rate"])
    [f] = report.findings
    assert f.outcome == "warning" and f.asset == "DS/S1/film_poses"
    assert "slower than the 30 fps asked for: stored at 24 fps with each source frame once" in f.message


# --- old MoSh: gender in shape_est_templatemodel -------------------------------------------
@pytest.mark.parametrize(
    "template, gender",
    [
        ("/is/ps/shared/data/body_models/smplh/male/model.pkl", "male"),
        ("C:\\models\\smplh\\female\\model.npz", "female"),
        ("/data/models/basicModel_f_lbs_10_207_0_v1.0.0.pkl", "female"),
        ("/data/models/basicmodel_m_lbs_10_207_0_v1.0.0.pkl", "male"),
        ("/x/SMPLH_neutral.pkl", "neutral"),
        ("/x/smplh/FEMALE/model.pkl", "female"),
    ],
)
def test_legacy_mosh_gender_from_template_model(template, gender):
    src = mosh_legacy()
    del src["gender"]
    src["shape_est_templatemodel"] = template
    m = read("old.pkl", py2_pickle(src, protocol=2))
    assert m.gender == gender


def test_legacy_mosh_template_without_gender_is_refused():
    with pytest.raises(UnknownGender, match="shape_est_templatemodel '/x/model.pkl' names no gender"):
        gender_from_model_path("/x/model.pkl", "p")
    src = mosh_legacy()
    del src["gender"]
    src["shape_est_templatemodel"] = "/x/model.pkl"
    with pytest.raises(UnknownGender, match="names no gender"):
        read("old.pkl", py2_pickle(src, protocol=0))


def test_legacy_mosh_gender_reaches_the_catalog(tmp_path):
    src = mosh_legacy(frames=60)
    del src["gender"]
    src["shape_est_templatemodel"] = "/is/ps/shared/data/body_models/smplh/female/model.pkl"
    tree = make_tree(tmp_path / "src", {"MoSh/S1/take.pkl": py2_pickle(src, protocol=2)})
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [tree]).ok
    e = read_catalog(lib).sequences["MoSh/S1/take"]
    assert (e.gender, e.gender_origin) == ("female", "file")


# --- MoSh++ pickles carrying an OmegaConf-like configuration -------------------------------
@contextlib.contextmanager
def fake_omegaconf():
    """Classes laid out like omegaconf's (DictConfig, ContainerMetadata, AnyNode), registered as
    modules only while pickling, so the pickle names them as real MoSh++ output does."""
    mods = {n: types.ModuleType(n) for n in ("omegaconf", "omegaconf.dictconfig", "omegaconf.base", "omegaconf.nodes")}

    class ContainerMetadata:
        def __init__(self):
            self.ref_type, self.object_type, self.optional, self.key, self.flags = object, dict, True, None, {}

    class AnyNode:
        def __init__(self, value):
            self._val, self._metadata = value, ContainerMetadata()

    class DictConfig:
        def __init__(self, content):
            self.__dict__["_content"] = {k: AnyNode(v) for k, v in content.items()}
            self.__dict__["_metadata"] = ContainerMetadata()
            self.__dict__["_parent"] = None

        def __getstate__(self):
            return {"_content": self._content, "_metadata": self._metadata, "_parent": None, "_flags_cache": None}

        def __setstate__(self, state):  # never called by assetkit: placeholders drop the state
            raise AssertionError("DictConfig.__setstate__ ran")

    for cls, mod in (
        (DictConfig, "omegaconf.dictconfig"),
        (ContainerMetadata, "omegaconf.base"),
        (AnyNode, "omegaconf.nodes"),
    ):
        cls.__module__, cls.__qualname__ = mod, cls.__name__
        setattr(mods[mod], cls.__name__, cls)
    saved = {n: sys.modules.get(n) for n in mods}
    sys.modules.update(mods)
    try:
        yield DictConfig
    finally:
        for n, m in saved.items():
            if m is None:
                sys.modules.pop(n, None)
            else:
                sys.modules[n] = m


def mosh_with_config(protocol: int, **overrides) -> bytes:
    with fake_omegaconf() as DictConfig:
        cfg = DictConfig({"surface_model": {"type": "smplx"}, "mocap": {"fname": "/data/take.c3d"}, "opt_weights": 1.5})
        src = mosh_stageii()
        src["stageii_debug_details"] = {**src["stageii_debug_details"], "cfg": cfg}
        src["cfg"] = cfg
        src.update({k: (DictConfig({"x": 1}) if v == "config" else v) for k, v in overrides.items()})
        return pickle.dumps(src, protocol=protocol)


@pytest.mark.parametrize("protocol", [0, 2, pickle.HIGHEST_PROTOCOL])
def test_mosh_pickle_with_configuration_object_loads(protocol):
    data = mosh_with_config(protocol)
    assert b"omegaconf.dictconfig" in data or b"omegaconf" in data
    assert "omegaconf" not in sys.modules
    m = read("take_stageii.pkl", data)
    ref = mosh_stageii()
    np.testing.assert_array_equal(m.pose[:, :66], ref["fullpose"][:, :66])
    assert (m.fps, m.gender, m.kind) == (60.0, "female", "mosh-stageii")
    assert "omegaconf" not in sys.modules and "omegaconf.dictconfig" not in sys.modules  # nothing imported


@pytest.mark.parametrize("field", ["fullpose", "trans", "betas", "gender", "mocap_frame_rate"])
def test_needed_field_that_is_a_configuration_object_is_refused(field):
    with pytest.raises(UnsafePickle, match=f"{field} is a omegaconf.dictconfig.DictConfig object"):
        read("take_stageii.pkl", mosh_with_config(2, **{field: "config"}))


def test_frame_rate_inside_a_configuration_object_is_refused():
    with fake_omegaconf() as DictConfig:
        src = {**mosh_stageii(), "stageii_debug_details": DictConfig({"mocap_frame_rate": 60.0})}
        data = pickle.dumps(src, protocol=2)
    with pytest.raises(UnsafePickle, match="stageii_debug_details is a omegaconf.dictconfig.DictConfig object"):
        read("take_stageii.pkl", data)


def test_call_inside_a_configuration_still_refused(tmp_path):
    import os

    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    src = {**mosh_stageii(), "cfg": {"nested": [Evil()]}}
    with pytest.raises(UnsafePickle, match="posix.system|os.system|nt.system"):
        read("x.pkl", pickle.dumps(src, protocol=2))
    assert not marker.exists()


# --- betas beyond 16 -----------------------------------------------------------------------
def mosh_300_betas(frames: int = 40) -> dict:
    src = mosh_legacy(frames=frames)
    betas = np.zeros(300)
    betas[:16] = np.random.default_rng(5).normal(0, 1, 16)
    src["shape_est_betas"] = betas
    return src


def test_300_betas_kept_in_data_and_layers_stay_clean(tmp_path):
    from assetkit import usd

    tree = make_tree(tmp_path / "src", {"MoSh/S1/take.pkl": py2_pickle(mosh_300_betas(), protocol=2)})
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [tree]).ok
    expect = np.asarray(mosh_300_betas()["shape_est_betas"], dtype=np.float32)
    e = read_catalog(lib).sequences["MoSh/S1/take"]
    np.testing.assert_array_equal(np.asarray(e.betas, dtype=np.float32), expect)
    # the layer: the first 16 and the count; the whole vector in data/poses/betas
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(lib.catalog("poses")))
    prim = layer.GetPrimAtPath(e.prim_path)
    assert len(prim.attributes["assetkit:betas"].default) == USD_BETAS
    assert prim.attributes["assetkit:betaCount"].default == 300
    stored = lib.root / prim.attributes["assetkit:betasFile"].default
    np.testing.assert_array_equal(np.load(stored), expect)
    # read from the layer alone (the JSON index removed), all 300 come back
    (lib.root / "data/poses/catalog-index.json").unlink()
    np.testing.assert_array_equal(np.asarray(read_catalog(lib).sequences["MoSh/S1/take"].betas, np.float32), expect)
    findings = usd.validate_usd(lib.catalog("poses"))
    assert [f for f in findings if f.severity in ("error", "warning")] == []


def test_betas_files_no_sequence_names_are_removed(tmp_path):
    tree = make_tree(tmp_path / "src", {"MoSh/S1/take.pkl": py2_pickle(mosh_300_betas(), protocol=2)})
    lib = Library(tmp_path / "lib")
    assert ingest(lib, [tree]).ok
    folder = lib.root / "data/poses/betas"
    assert len(list(folder.iterdir())) == 1
    src = mosh_300_betas()
    src["shape_est_betas"] = src["shape_est_betas"][:16]  # the take re-exported with 16 betas
    (tree / "MoSh/S1/take.pkl").write_bytes(py2_pickle(src, protocol=2))
    assert ingest(lib, [tree]).ok
    assert list(folder.iterdir()) == []


def test_transfer_betas_truncates_zero_extras_and_refuses_others(default_lib, tmp_path):
    from assetkit.identity.body_transfer import transfer_betas
    from assetkit.identity.fits import trim_betas
    from assetkit.identity.store import load_body_fit

    path = tmp_path / "take.pkl"
    path.write_bytes(py2_pickle(mosh_300_betas(), protocol=2))
    r = run(["identity", "transfer-betas", "--from-file", path, "-L", default_lib.root, "--json"])
    assert r.exit_code == 0, r.output
    assert "note: 300 betas truncated to the model's 16: betas 17..300 are all zero" in r.stderr
    t = load_body_fit(default_lib).fit.genders["male"]
    np.testing.assert_allclose(
        json.loads(r.stdout), transfer_betas(t.offset, t.matrix, mosh_300_betas()["shape_est_betas"][:16])
    )
    bad = mosh_300_betas()
    bad["shape_est_betas"][40] = 0.3
    path.write_bytes(py2_pickle(bad, protocol=2))
    r = run(["identity", "transfer-betas", "--from-file", path, "-L", default_lib.root])
    assert r.exit_code == 2 and r.stdout == ""
    assert "300 betas given but the model has 16 shape components, and 1 of betas 17..300 are not zero" in r.stderr
    assert "first: beta 41" in r.stderr
    with pytest.raises(BadShape, match="refusing to drop them"):
        trim_betas(np.r_[np.zeros(16), 1e-9], 16)
    assert (
        trim_betas(np.zeros(10), 16) == (pytest.approx(np.zeros(10)), None) or trim_betas(np.zeros(10), 16)[1] is None
    )


# --- files that are not what they seem -----------------------------------------------------
def test_motion_keys_without_poses_are_rejected_naming_the_key():
    src = smplh_npz(frames=30)
    del src["poses"]
    with pytest.raises(MissingKey, match="missing key 'poses': the file has motion keys"):
        read("walk_poses.npz", npz_bytes(src))
    smplx = {"trans": np.zeros((30, 3)), "mocap_frame_rate": np.array(120.0), "betas": np.zeros(16), "gender": "male"}
    with pytest.raises(MissingKey, match=r"missing key 'poses' \(or root_orient and pose_body\)"):
        read("walk_stageii.npz", npz_bytes(smplx))
    # a subject shape file is still one
    shape = read("shape.npz", npz_bytes({"betas": np.zeros(16), "gender": np.array("male")}))
    assert type(shape).__name__ == "SubjectShape"


def test_ingest_of_a_missing_path_exits_2_and_creates_nothing(tmp_path):
    lib = tmp_path / "lib"
    r = run(["ingest", tmp_path / "nothing_here", "-L", lib])
    assert r.exit_code == 2
    assert "does not exist" in r.stderr and "nothing was ingested" in r.stderr and "nothing_here" in r.stderr
    assert not lib.exists()
    with pytest.raises(BadArgument, match="source path does not exist"):
        ingest(Library(lib), [tmp_path / "nope_poses.npz"])
    assert not lib.exists()


# --- USD findings name their site ----------------------------------------------------------
def test_usd_findings_name_prim_and_attribute(tmp_path):
    from pxr import Sdf

    from assetkit.qa.usd_rules import _ascii_offenders, site_text

    assert site_text("/Library/Poses/A/b.assetkit:betas") == " (attribute assetkit:betas of prim /Library/Poses/A/b)"
    assert site_text("/Library/Poses") == " (prim /Library/Poses)"
    assert "no prim or attribute" in site_text("")
    layer = Sdf.Layer.CreateNew(str(tmp_path / "big.usda"))
    prim = Sdf.PrimSpec(layer, "Root", Sdf.SpecifierDef, "Scope")
    child = Sdf.PrimSpec(prim, "Seq", Sdf.SpecifierDef, "Scope")
    attr = Sdf.AttributeSpec(child, "assetkit:betas", Sdf.ValueTypeNames.FloatArray)
    attr.default = [0.0] * 300
    layer.Save()
    assert _ascii_offenders(str(tmp_path / "big.usda")) == ": attribute assetkit:betas of prim /Root/Seq (300 values)"
