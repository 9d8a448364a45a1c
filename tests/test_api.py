"""The public Python API (``import assetkit``): a light import, the default library and its
domain accessors, samplers returning in-memory tables equal to what they write, recipe rows
regenerated from a manifest, and the library's policies (read-only default library, lock)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import assetkit
from assetkit.errors import BadArgument, LibraryError, LibraryLocked, ReadOnlyLibrary
from assetkit.lock import LibraryLock
from assetkit.recipes.params import RecipeParams

from .sampling_fixtures import build_sources

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("pxr", "sklearn", "colour", "OpenImageIO", "bpy", "pyarrow", "pandas", "typer", "rich")


def test_import_is_light():
    """``import assetkit`` (and reaching the API's names) loads none of the heavy dependencies."""
    code = (
        "import sys, assetkit; assetkit.open_library; assetkit.Recipes; assetkit.Library; "
        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
        env={"PYTHONPATH": str(REPO)},
    )
    assert out.stdout.strip() == "", f"imported at import time: {out.stdout.strip()}"


def test_public_names():
    for name in ("open_library", "Library", "Recipes", "AssetkitError", "export_pose", "__version__"):
        assert name in dir(assetkit) and name in assetkit.__all__


@pytest.fixture(scope="module")
def api_lib(default_lib):
    lib = assetkit.open_library()
    assert lib.root == default_lib.root and lib.is_default
    return lib


def test_domain_accessors(api_lib, default_lib):
    from assetkit import domains

    assert api_lib.domains() == list(domains.names()) and {"poses", "textures", "clothing", "identity"} <= set(
        api_lib.domains()
    )
    for name in api_lib.domains():  # every registered domain, also as an attribute
        assert getattr(api_lib, name).name == name and isinstance(getattr(api_lib, name).summary(), dict)
    poses = api_lib.poses.catalog
    assert len(poses.sorted_sequences()) == api_lib.poses.summary()["sequences"] == 36
    assert "face/f01_0" in {e.texture_id for e in api_lib.textures.catalog.entries.values()}
    assert api_lib.clothing.summary()["garments"] == len(
        [e for e in api_lib.clothing.catalog.entries.values() if e.kind == "garment"]
    )
    fits = api_lib.identity.catalog
    assert fits["body"].fit_hash.startswith("sha256:") and fits["face"].fit.dims == 48
    info = api_lib.info()
    assert info["content_hash"] == api_lib.content_hash() == default_lib.content_hash()
    with pytest.raises(BadArgument, match="unknown domain 'wardrobe'; assetkit knows poses"):
        api_lib.domain("wardrobe")
    with pytest.raises(AttributeError, match="no attribute 'wardrobe'"):
        api_lib.wardrobe  # noqa: B018


def test_open_library_errors(tmp_path):
    with pytest.raises(LibraryError, match="does not exist"):
        assetkit.open_library(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(LibraryError, match="not an assetkit library"):
        assetkit.open_library(tmp_path / "empty")
    lib = assetkit.open_library(tmp_path / "new", create=True)
    assert not lib.is_default and lib.root == (tmp_path / "new").absolute()


def _same_rows(a: pa.Table, b: pa.Table) -> bool:
    return a.replace_schema_metadata(None).equals(b.replace_schema_metadata(None))


@pytest.mark.parametrize(
    "method, kwargs",
    [
        ("sample_poses", {"n": 300, "seed": 4, "mirror_prob": 0.3}),
        ("sample_textures", {"n": 200, "seed": 4, "stratify": "monk"}),
        ("sample_clothing", {"n": 200, "seed": 4, "probabilities": {"gloves": 0.5}}),
        ("sample_identities", {"n": 90, "seed": 4, "gender_mix": "1,2,0"}),
        ("sample_recipes", {"n": 40, "seed": 4, "frames_per_identity": 3, "shards": 2}),
    ],
)
def test_samplers_return_the_table_they_write(api_lib, tmp_path, method, kwargs):
    """Without ``out`` every sampler returns a pyarrow.Table (provenance in its schema) holding
    exactly the rows, and the metadata, it writes to a file."""
    table = getattr(api_lib, method)(**kwargs)
    assert isinstance(table, pa.Table) and table.num_rows == kwargs["n"]
    meta = json.loads(table.schema.metadata[b"assetkit"])
    assert meta["seed"] == 4 and meta["library_content_hash"] == api_lib.content_hash()
    frame = table.to_pandas()
    assert len(frame) == kwargs["n"] and list(frame.columns) == table.column_names
    if method == "sample_recipes":
        result = api_lib.sample_recipes(**kwargs, out=tmp_path / "rec")
        files = [tmp_path / "rec" / s["file"] for s in result.manifest["shards"]]
        written = pa.concat_tables([pq.read_table(f) for f in files])
        assert {k: v for k, v in meta.items() if k != "shard"} == {
            k: v for k, v in json.loads(written.schema.metadata[b"assetkit"]).items() if k != "shard"
        }
    else:
        getattr(api_lib, method)(**kwargs, out=tmp_path / "t.parquet")
        written = pq.read_table(tmp_path / "t.parquet")
        assert json.loads(written.schema.metadata[b"assetkit"]) == meta
    assert _same_rows(table, written)
    assert table.schema.remove_metadata().equals(written.schema.remove_metadata())


def test_recipe_rows_regenerate_from_the_manifest(api_lib, tmp_path):
    result = api_lib.sample_recipes(n=25, seed=11, shards=3, frames_per_identity=2, gender_mix="2,1,1", out=tmp_path)
    stored = pa.concat_tables(pq.read_table(tmp_path / s["file"]) for s in result.manifest["shards"])
    for target in (tmp_path, tmp_path / "manifest.json"):
        recipes = assetkit.Recipes.from_manifest(target)
        assert recipes.params.to_dict() == result.manifest["parameters"]
        for i, j in ((0, 25), (7, 12), (24, 25), (3, 3)):  # across shard boundaries, one row, none
            assert _same_rows(recipes.rows(i, j), stored.slice(i, j - i))
    with pytest.raises(BadArgument, match="0 <= start <= stop <= n"):
        recipes.rows(20, 30)


def test_recipes_from_manifest_refuses_another_library(api_lib, tmp_path):
    api_lib.sample_recipes(n=4, seed=0, out=tmp_path / "rec")
    other = assetkit.open_library(tmp_path / "other", create=True)
    other.ingest([build_sources(tmp_path / "src", expressions=False) / "amass"], workers=1)
    with pytest.raises(LibraryError, match="regenerated rows would differ"):
        assetkit.Recipes.from_manifest(tmp_path / "rec", library=other)


def test_recipe_params_from_dict_round_trip_and_errors():
    params = RecipeParams(n=9, seed=2, gender_mix=(1.0, 0.0, 2.0), outfit_probabilities={"gloves": 0.1})
    params.pose.mirror_prob = 0.25
    back = RecipeParams.from_dict(json.loads(json.dumps(params.to_dict())))
    assert back.to_dict() == params.to_dict() and back.pose.mirror_prob == 0.25 and back.gender_mix == (1.0, 0.0, 2.0)
    with pytest.raises(BadArgument, match="unknown recipe parameter.*colour"):
        RecipeParams.from_dict({"n": 3, "colour": "red"})
    with pytest.raises(BadArgument, match="unknown pose parameter.*warp"):
        RecipeParams.from_dict({"n": 3, "pose": {"warp": 1}})


def test_unknown_sampler_option_is_named(api_lib):
    with pytest.raises(BadArgument, match="sample_poses: unknown option.*mirror_probability.*known: balance"):
        api_lib.sample_poses(n=3, mirror_probability=0.5)
    with pytest.raises(BadArgument, match="stratify must be none or monk"):
        api_lib.sample_textures(n=3, stratify="tone")


def test_default_library_is_read_only(api_lib, default_lib, tmp_path):
    """Content writes to the embedded default library are refused by the library itself, so the
    API is as safe as the CLI; derived data (pose classes) may still be written."""
    before = default_lib.content_hash()
    src = build_sources(tmp_path / "src", expressions=False)
    with pytest.raises(ReadOnlyLibrary, match="embedded default library is generated and read-only"):
        api_lib.ingest([src / "amass"])
    with pytest.raises(ReadOnlyLibrary):
        api_lib.fit_face()
    with pytest.raises(ReadOnlyLibrary):
        api_lib.fit_body()
    api_lib.classify_poses(components=8)  # derived: allowed
    assert default_lib.content_hash() == before


def test_writes_take_the_library_lock(tmp_path):
    src = build_sources(tmp_path / "src", expressions=False)
    lib = assetkit.open_library(tmp_path / "lib", create=True)
    report = lib.ingest([src / "amass"], workers=1)
    assert report.ok and report.counts["ingested"] == 6
    with LibraryLock(lib.root, timeout=0):
        with pytest.raises(LibraryLocked):
            lib.ingest([src / "mano"], lock_timeout=0)
        with pytest.raises(LibraryLocked):
            lib.classify_poses(components=2, subsample=100, lock_timeout=0)
    classes = lib.classify_poses(components=2, subsample=100, lock_timeout=0)
    assert classes.meta["components"] == 2 and np.isfinite(classes.tpose_prob).all()
