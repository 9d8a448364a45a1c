"""``sample-poses --shards K [--shard-index I]`` and ``merge-manifest`` of pose shards: the same
bytes however the shards are written, the rows of the one-file table, and every refusal."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from assetkit.api import merge_manifest as api_merge
from assetkit.cli import app
from assetkit.errors import BadArgument, BadManifest, UnreadableFile
from assetkit.poses.sample import PoseSampleParams, sample_poses
from assetkit.poses.shards import PoseShardsResult, plan_shards, write_pose_shards
from assetkit.sharding import merge_manifest
from tests.sampling_fixtures import build_library

# 3 shards over 66,001 rows: shard 2 spans a CHUNK_ROWS (65,536) boundary of the one-file table.
PARAMS = dict(n=66_001, seed=5, components=6, hand_splice_prob=0.3)
K = 3


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return build_library(tmp_path_factory.mktemp("shards"))


def _files(folder) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def reference(lib, tmp_path_factory):
    """One run writing all K shards, and the one-file table of the same parameters."""
    out = tmp_path_factory.mktemp("ref") / "all"
    write_pose_shards(lib, PoseSampleParams(**PARAMS), out, K)
    one = tmp_path_factory.mktemp("one") / "t.parquet"
    sample_poses(lib, PoseSampleParams(**PARAMS), one)
    return _files(out), pq.read_table(one)


def test_plan_is_contiguous_and_near_equal():
    assert plan_shards(10, 3) == [(0, 3), (3, 6), (6, 10)]
    assert plan_shards(7, 7) == [(k, k + 1) for k in range(7)]


def test_shards_one_at_a_time_merge_to_the_same_bytes(lib, reference, tmp_path):
    files, _ = reference
    out = tmp_path / "p"
    for k in (2, 0, 1):  # any order, as an array job finishes them
        part = write_pose_shards(lib, PoseSampleParams(**PARAMS), out, K, shard_index=k)
        assert [s["file"] for s in part.manifest["shards"]] == [f"shard-0000{k}-of-00003.parquet"]
        assert (out / f"shard-0000{k}-of-00003.manifest.json").is_file()
        assert not (out / "manifest.json").exists()
    merged = api_merge(out)
    assert _files(out) == files  # shard manifests gone; shards and manifest.json a single run's bytes
    assert merged.manifest == json.loads(files["manifest.json"])


def test_the_library_is_hashed_once_per_run(lib, reference, tmp_path, monkeypatch):
    """The run hashes the library and hands the hash to every shard (a worker gets it in its
    job): one hash whatever K, and the same bytes."""
    from assetkit.library import Library

    files, _ = reference
    real = Library.content_hash
    calls = []

    def counted(self, domains=None):
        if domains is None:  # the whole library's (the pose classes check the poses' own)
            calls.append(domains)
        return real(self, domains)

    monkeypatch.setattr(Library, "content_hash", counted)
    out = tmp_path / "p"
    write_pose_shards(lib, PoseSampleParams(**PARAMS), out, K)
    assert len(calls) == 1
    assert _files(out) == files


def test_shards_hold_the_rows_of_the_one_file_table(reference):
    files, one = reference
    manifest = json.loads(files["manifest.json"])
    tables = [pq.read_table(pa.BufferReader(files[e["file"]])) for e in manifest["shards"]]
    assert [e["rows"] for e in manifest["shards"]] == [list(r) for r in plan_shards(PARAMS["n"], K)]
    assert pa.concat_tables(tables).equals(one)
    meta = [json.loads(t.schema.metadata[b"assetkit"]) for t in tables]
    assert [m["shard"] for m in meta] == [
        {"index": k, "of": K, "rows": e["rows"]} for k, e in enumerate(manifest["shards"])
    ]
    # per-shard counts add up to the manifest's, which are the one-file table's
    whole = json.loads(one.schema.metadata[b"assetkit"])
    assert manifest["counts"] == {"per_class": whole["counts_per_class"], "per_dataset": whole["counts_per_dataset"]}
    for group, key in (("per_class", "counts_per_class"), ("per_dataset", "counts_per_dataset")):
        assert {k: sum(m[key][k] for m in meta) for k in meta[0][key]} == manifest["counts"][group]
    assert manifest["rows"] == PARAMS["n"] and manifest["shard_count"] == K
    assert manifest["metadata"]["weights"] == whole["weights"]
    assert (
        sum(
            np.asarray(t.column("sample_id"))[0] == e["rows"][0]
            for t, e in zip(tables, manifest["shards"], strict=True)
        )
        == K
    )


def test_merge_refuses_what_is_not_one_run(lib, tmp_path):
    out = tmp_path / "p"
    with pytest.raises(BadManifest, match="no shard manifests"):
        api_merge(out)
    params = PoseSampleParams(**PARAMS)
    write_pose_shards(lib, params, out, K, shard_index=0)
    with pytest.raises(BadManifest, match=r"shards \[1, 2\] of 3 are not written yet"):
        api_merge(out)
    write_pose_shards(lib, PoseSampleParams(**{**PARAMS, "seed": 6}), out, K, shard_index=1)
    with pytest.raises(BadManifest, match="disagrees with .* on parameters, seed"):
        api_merge(out)
    write_pose_shards(lib, params, out, K, shard_index=1)  # replaces shard 1's part
    part = out / "shard-00001-of-00003.manifest.json"
    m = json.loads(part.read_text())
    part.write_text(json.dumps({**m, "library_content_hash": "sha256:" + "0" * 64}))
    with pytest.raises(BadManifest, match="on library_content_hash"):
        api_merge(out)
    write_pose_shards(lib, params, out, K, shard_index=1)
    write_pose_shards(lib, params, out, 4, shard_index=3)  # another shard count: 4 shards, not 3
    with pytest.raises(BadManifest, match="shard_count"):
        api_merge(out)
    (out / "shard-00003-of-00004.manifest.json").unlink()
    write_pose_shards(lib, params, out, K, shard_index=2)
    (out / "shard-00002-of-00003.parquet").write_bytes(b"truncated")
    with pytest.raises(BadManifest, match="shard-00002-of-00003.parquet is missing or differs"):
        api_merge(out)
    (out / "shard-00002-of-00003.parquet").unlink()
    with pytest.raises(BadManifest, match="missing or differs"):
        api_merge(out)
    write_pose_shards(lib, params, out, K, shard_index=2)
    merged = merge_manifest(out)  # the kind's result, picked from the parts' table
    assert isinstance(merged, PoseShardsResult) and len(merged.manifest["shards"]) == K


def test_a_part_of_another_table_or_version_is_named(lib, tmp_path):
    out = tmp_path / "p"
    out.mkdir()
    (out / "shard-00000-of-00001.manifest.json").write_text(json.dumps({"table": "textures"}))
    with pytest.raises(BadManifest, match="table 'textures'"):
        merge_manifest(out)
    (out / "shard-00000-of-00001.manifest.json").write_text("{not json")
    with pytest.raises(UnreadableFile, match="unreadable"):
        merge_manifest(out)
    (out / "shard-00000-of-00001.manifest.json").write_text(json.dumps({"table": "poses", "schema_version": 99}))
    with pytest.raises(Exception, match="99"):
        api_merge(out)


@pytest.mark.parametrize(
    "shards, index, text",
    [
        (3, 3, r"--shard-index must be in 0..2"),
        (3, -1, r"--shard-index must be in 0..2"),
        (0, None, "--shards must be"),
    ],
)
def test_bad_shard_arguments(lib, tmp_path, shards, index, text):
    with pytest.raises(BadArgument, match=text):
        write_pose_shards(lib, PoseSampleParams(n=10, components=6), tmp_path / "p", shards, shard_index=index)


def test_more_shards_than_rows_is_refused(lib, tmp_path):
    with pytest.raises(BadArgument, match="at most --n"):
        write_pose_shards(lib, PoseSampleParams(n=2, components=6), tmp_path / "p", 3)


def test_cli_shards_merge_and_errors(lib, reference, tmp_path):
    files, _ = reference
    runner = CliRunner()
    base = ["sample-poses", "-L", str(lib.root), "--n", str(PARAMS["n"]), "--seed", str(PARAMS["seed"])]
    base += ["--components", "6", "--hand-splice-prob", "0.3", "--shards", str(K)]
    r = runner.invoke(app, [*base, "--shard-index", "3", "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "--shard-index must be in 0..2" in r.stderr
    r = runner.invoke(app, [*base, "--format", "csv", "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "shards are Parquet" in r.stderr
    r = runner.invoke(app, [*base[:-2], "--shard-index", "0", "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "--shard-index needs --shards" in r.stderr
    out = tmp_path / "p"
    for k in range(K):
        r = runner.invoke(app, [*base, "--out", str(out), "--shard-index", str(k)])
        assert r.exit_code == 0 and "merge-manifest" in r.stdout, r.output
    r = runner.invoke(app, ["merge-manifest", str(out), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["manifest"]["rows"] == PARAMS["n"]
    assert _files(out) == files
    with pytest.raises(BadManifest, match="no shard manifests"):  # merged: its parts are gone
        api_merge(out)


@pytest.mark.dask
def test_shards_on_a_cluster_give_the_same_bytes(lib, reference, tmp_path):
    """With a Dask client each shard is one task, written by a worker: the same folder."""
    pytest.importorskip("distributed", reason="dask[distributed] is not installed (assetkit[dask])")
    from assetkit.cluster import dask_client

    files, _ = reference
    with dask_client(workers=2) as client:
        write_pose_shards(lib, PoseSampleParams(**PARAMS), tmp_path / "p", K, client=client)
    assert _files(tmp_path / "p") == files


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda m: m.pop("counts"), "lacks its counts"),
        (lambda m: m["shards"][0].pop("sha256"), "lacks its sha256"),
        (lambda m: m["shards"][0].update(rows=[0]), r"rows must be \[start, stop\]"),
        (lambda m: m["shards"][0].update(rows=["0", "9"]), r"rows must be \[start, stop\]"),
        (lambda m: m["shards"][0].update(file="../elsewhere.parquet"), "plain file name"),
        (lambda m: m["shards"][0].pop("file"), "plain file name"),
        (lambda m: m.update(shards=[m["shards"][0], m["shards"][0]]), "exactly one shard"),
        (lambda m: m.update(shards="shard-0"), "exactly one shard"),
        (lambda m: m.pop("rows"), "lacks or mistypes the field 'rows'"),
        (lambda m: m.update(counts={"per_class": 3}), "counts lack or mistype"),
    ],
)
def test_a_malformed_part_is_named_not_a_traceback(lib, tmp_path, edit, message):
    out = tmp_path / "p"
    write_pose_shards(lib, PoseSampleParams(**{**PARAMS, "n": 300}), out, 1, shard_index=0)
    part = out / "shard-00000-of-00001.manifest.json"
    m = json.loads(part.read_text())
    edit(m)
    part.write_text(json.dumps(m))
    with pytest.raises(BadManifest, match=message) as err:
        merge_manifest(out)
    assert part.name in str(err.value)
