"""Recipe shards written by several local processes (``assetkit sample --processes``): the bytes
of a one-process run, the choice of how many, and the errors."""

from __future__ import annotations

from pathlib import Path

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


def test_a_bad_processes_value_changes_nothing(default_lib, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "manifest.json").write_text("{}")  # an earlier run's
    for bad in (0, "4", True):
        with pytest.raises(BadArgument, match="--processes must be an integer >= 1"):
            write_recipes(default_lib, RecipeParams(n=600, shards=3), out, processes=bad)
        with pytest.raises(BadArgument, match="--processes must be an integer >= 1"):
            write_recipes(default_lib, RecipeParams(n=600, shards=3), tmp_path / "new", processes=bad)
    assert (out / "manifest.json").read_text() == "{}" and not (tmp_path / "new").exists()


_RUN = """
import sys
from assetkit.errors import ClusterError
from assetkit.library import Library
from assetkit.recipes.params import RecipeParams
from assetkit.recipes.shards import write_recipes
if __name__ == "__main__":
    try:
        write_recipes(Library(sys.argv[1], embedded=True), RecipeParams(n=400_000, shards=4, frames_per_identity=5),
                      sys.argv[2], processes=2)
    except ClusterError as exc:
        print("ClusterError:", exc.message, flush=True)
        sys.exit(3)
"""


def _children(pid: int) -> list[int]:
    """Pids of the shard processes of ``pid`` (its multiprocessing ``spawn`` children)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmd = (stat.parent / "cmdline").read_bytes()
        except OSError:
            continue
        if int(fields[1]) == pid and b"spawn_main" in cmd and b"resource_tracker" not in cmd:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _start(default_lib, tmp_path):
    import os
    import subprocess
    import sys
    import time

    script = tmp_path / "run.py"
    script.write_text(_RUN)
    root = Path(__file__).resolve().parent.parent
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen(
        [sys.executable, str(script), str(default_lib.root), str(tmp_path / "out")],
        env=env,
        stdout=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # until both shard processes are writing
        kids = _children(proc.pid)
        if len(kids) == 2 and any(p.name.startswith(".tmp-") for p in (tmp_path / "out").glob("*")):
            return proc, kids
        time.sleep(0.2)
    proc.kill()
    raise AssertionError("the shard processes did not start")


def _gone(pids, seconds: float) -> bool:
    import time

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not any(_alive(p) for p in pids):
            return True
        time.sleep(0.2)
    return False


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux) to find the processes")
def test_shard_processes_end_when_their_parent_is_killed(default_lib, tmp_path):
    import os
    import signal

    proc, kids = _start(default_lib, tmp_path)
    os.kill(proc.pid, signal.SIGKILL)  # no chance to stop its pool
    proc.wait(timeout=30)
    assert _gone(kids, 30), "shard processes outlived their parent"
    assert not [p.name for p in (tmp_path / "out").iterdir() if p.name.startswith(".tmp-")]
    assert not (tmp_path / "out" / "manifest.json").exists()


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux) to find the processes")
def test_a_shard_process_that_dies_ends_the_run_with_a_clear_error_and_no_temp_files(default_lib, tmp_path):
    import os
    import signal

    proc, kids = _start(default_lib, tmp_path)
    os.kill(kids[0], signal.SIGKILL)  # the OOM killer, say
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 3 and "a process writing recipe shards died" in out
    assert _gone(kids, 30)
    assert not [p.name for p in (tmp_path / "out").iterdir() if p.name.startswith(".tmp-")]
    assert not (tmp_path / "out" / "manifest.json").exists()
