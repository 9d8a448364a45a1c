"""Recipe shards written by several local processes (``assetkit sample --processes``): the bytes
of a one-process run, the choice of how many, and the errors."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.errors import BadArgument
from assetkit.recipes.params import RecipeParams
from assetkit.recipes.shards import PROCESS_MIN_ROWS, ShardJob, local_processes, write_recipes


def _tree(folder) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_two_processes_write_the_bytes_of_one(default_lib, tmp_path):
    params = RecipeParams(n=1203, seed=11, shards=3, frames_per_identity=3)
    one = write_recipes(default_lib, params, tmp_path / "one", processes=1)
    two = write_recipes(default_lib, params, tmp_path / "two", processes=2)
    assert one.manifest == two.manifest
    assert _tree(tmp_path / "one") == _tree(tmp_path / "two")  # shards and manifest, byte for byte
    assert len(two.manifest["shards"]) == 3


def test_a_shard_that_cannot_be_written_stops_the_run_without_a_manifest(default_lib, tmp_path):
    out = tmp_path / "out"
    (out / "shard-00001-of-00003.parquet").mkdir(parents=True)  # a folder where shard 1 goes
    with pytest.raises(BadArgument, match="shard-00001-of-00003.parquet") as err:
        write_recipes(default_lib, RecipeParams(n=600, seed=1, shards=3), out, processes=2)
    assert "directory" in err.value.message
    assert not (out / "manifest.json").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".tmp")]  # no temp file left


def _jobs(k: int, usd: bool = False) -> list[ShardJob]:
    return [ShardJob("/lib", False, RecipeParams(n=10, shards=1), "/out", i, usd, "sha256:0") for i in range(k)]


def test_how_many_processes(monkeypatch):
    import assetkit.recipes.shards as shards

    monkeypatch.setattr(shards, "_cores", lambda: 2)
    big = RecipeParams(n=8 * PROCESS_MIN_ROWS, shards=8)
    small = RecipeParams(n=8 * PROCESS_MIN_ROWS - 8, shards=8)  # just under the rows per shard
    assert local_processes("auto", _jobs(8), big) == 2  # one per core
    assert local_processes("auto", _jobs(8), small) == 1
    assert local_processes("auto", _jobs(1), big) == 1  # one shard: this process
    assert local_processes("auto", _jobs(8, usd=True), big) == 1  # USD layers: this process
    monkeypatch.setattr(shards, "_cores", lambda: 16)
    assert local_processes("auto", _jobs(8), big) == 8  # at most one per shard
    assert local_processes(3, _jobs(8), small) == 3  # asked for: as asked
    assert local_processes(5, _jobs(2), small) == 2  # no more than the shards
    for bad in (0, -1, True, "two", 1.5):
        with pytest.raises(BadArgument, match="--processes must be an integer >= 1"):
            local_processes(bad, _jobs(2), small)


def test_cli_processes_option(default_lib, tmp_path):
    runner = CliRunner()
    base = ["sample", "--library", str(default_lib.root), "--n", "40", "--shards", "2"]
    r = runner.invoke(app, [*base, "--processes", "0", "--out", str(tmp_path / "a")])
    assert r.exit_code != 0 and "--processes must be an integer >= 1" in r.output
    r = runner.invoke(app, [*base, "--processes", "2", "--workers", "1", "--out", str(tmp_path / "b")])
    assert r.exit_code != 0 and "with a Dask cluster its workers write the shards" in r.output
    r = runner.invoke(app, [*base, "--processes", "1", "--out", str(tmp_path / "c")])
    assert r.exit_code == 0, r.output
