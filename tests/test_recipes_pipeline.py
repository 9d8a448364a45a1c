"""Recipe rows composed in parts on worker threads (assetkit.recipes.pipeline): the same rows
and the same Parquet bytes as one ``RecipeSampler.rows`` call per chunk, for any number of
threads; the data pages of two default-library samples written by ``write_recipes`` (worker
threads, background row-group writes, shards) equal those of that plain path; ``assetkit
sample`` imports neither pandas nor anything it does not need."""

from __future__ import annotations

import hashlib
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from assetkit.recipes.compose import RecipeSampler
from assetkit.recipes.params import RecipeParams
from assetkit.recipes.pipeline import CHUNK_ROWS, chunk_tables, chunks
from assetkit.recipes.shards import plan_shards, write_recipes
from assetkit.tables import TableWriter


def pages_sha256(path: Path) -> str:
    """sha256 of a Parquet file's row groups (everything before the footer): the encoded data,
    independent of the provenance metadata (assetkit version, parameters) the footer holds."""
    data = path.read_bytes()
    (footer,) = struct.unpack("<i", data[-8:-4])
    return hashlib.sha256(data[: len(data) - 8 - footer]).hexdigest()


@pytest.fixture(scope="module")
def sampler(default_lib):
    return RecipeSampler(default_lib, RecipeParams(n=12_000, seed=4, frames_per_identity=3))


def test_chunks_by_hand():
    assert chunks(10, 31, chunk_rows=8, part_rows=3) == [
        [(10, 13), (13, 16), (16, 18)],
        [(18, 21), (21, 24), (24, 26)],
        [(26, 29), (29, 31)],
    ]
    assert chunks(5, 5) == []
    with pytest.raises(ValueError, match="must be >= 1"):
        chunks(0, 10, chunk_rows=0)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    start=st.integers(0, 3000),
    rows=st.integers(1, 2500),
    chunk_rows=st.integers(1, 1500),
    part_rows=st.integers(1, 700),
    threads=st.sampled_from([1, 2, 3]),
)
def test_tables_are_the_rows_of_each_chunk(sampler, start, rows, chunk_rows, part_rows, threads):
    stop = start + rows
    got = list(chunk_tables(sampler, start, stop, threads=threads, chunk_rows=chunk_rows, part_rows=part_rows))
    bounds = [(c[0][0], c[-1][1]) for c in chunks(start, stop, chunk_rows, part_rows)]
    assert [t.num_rows for t in got] == [b - a for a, b in bounds]
    for table, (a, b) in zip(got, bounds, strict=True):
        assert table.equals(sampler.rows(a, b))


def _one_rows_call_per_chunk(sampler, start: int, stop: int, rows: int) -> list:
    """Rows ``[start, stop)`` as one ``RecipeSampler.rows`` call per ``rows`` rows: the plain path."""
    return [sampler.rows(c, min(c + rows, stop)) for c in range(start, stop, rows)]


def _write(sampler, tables, path: Path) -> str:
    with TableWriter(path, sampler.schema()) as writer:
        for t in tables:
            writer.write(t)
        writer.finish({"test": True})
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("threads", [1, 2])
def test_parquet_bytes_as_one_array_per_chunk(sampler, tmp_path, threads):
    """Chunks of 8192 rows put two 1 MiB pages in the wide list columns (poses, 63 floats a
    row), whose writer batches end on row boundaries: their parts are joined, the flat ones not."""
    a, b, rows = 1001, 12_000, 8192
    one = _one_rows_call_per_chunk(sampler, a, b, rows)
    parts = list(chunk_tables(sampler, a, b, threads=threads, chunk_rows=rows, part_rows=2048))
    assert any(c.num_chunks > 1 for t in parts for c in t.columns)  # the flat columns kept as parts
    assert _write(sampler, parts, tmp_path / "parts.parquet") == _write(sampler, one, tmp_path / "one.parquet")


# Parameter sets of two default-library samples: one shard with scene columns, and two shards
# with an outfit per frame and no scene columns. Their expected pages come from the plainest
# writer there is (one `RecipeSampler.rows` call per row group, written on the calling thread),
# not from stored hashes, which depended on the machine the embedded library was built on: on
# another CPU its fits and texture statistics differ in the last bits, and under another pyarrow
# its face fit hash (the face table's footer names its writer). docs/benchmarks.md, fifth session.
SAMPLES = [(40_000, 7, 3, False, 1, True), (20_000, 1, 1, True, 2, False)]


@pytest.mark.parametrize("key", SAMPLES)
def test_shard_pages_equal_one_rows_call_per_row_group(default_lib, tmp_path, key):
    n, seed, frames, per_frame, shards, scene = key
    params = RecipeParams(
        n=n, seed=seed, frames_per_identity=frames, outfit_per_frame=per_frame, shards=shards, scene_columns=scene
    )
    result = write_recipes(default_lib, params, tmp_path / "r")
    assert [s["rows"] for s in result.manifest["shards"]] == [
        [r0, r1] for _, _, r0, r1 in plan_shards(params.identities, frames, n, shards)
    ]
    sampler = RecipeSampler(default_lib, params)
    for shard in result.manifest["shards"]:
        r0, r1 = shard["rows"]
        _write(sampler, _one_rows_call_per_chunk(sampler, r0, r1, CHUNK_ROWS), tmp_path / "plain.parquet")
        assert pages_sha256(tmp_path / "r" / shard["file"]) == pages_sha256(tmp_path / "plain.parquet")


def test_sample_imports_no_pandas(default_lib, tmp_path):
    """pyarrow imports pandas (0.2-1 s) on pa.array, Array.to_numpy and np.asarray of Arrow
    arrays; `assetkit sample` builds every column without them, and its process allocates
    Arrow buffers with the system allocator (chosen before pyarrow is imported)."""
    code = (
        "import sys; from assetkit.cli import main; sys.argv = ['assetkit', 'sample', '--library', "
        f"{str(default_lib.root)!r}, '--n', '3000', '--out', {str(tmp_path / 'r')!r}]\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "import pyarrow; print('pandas' in sys.modules, pyarrow.default_memory_pool().backend_name)"
    )
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False system", out.stderr
    assert (tmp_path / "r" / "manifest.json").is_file()


def test_skin_without_strings_same_draws(default_lib):
    from assetkit.textures.index import load_index
    from assetkit.textures.sample import sample_skin

    index = load_index(default_lib)
    genders = np.array(["male", "female", "neutral"] * 50)
    u = np.random.default_rng(3).random((genders.size, 3))
    full = sample_skin(index, face_genders=genders, uniforms=u)
    lean = sample_skin(index, face_genders=genders, uniforms=u, strings=False)
    from assetkit.textures.sample import FILE_ROLES

    files = {f"{side}_{role}" for side in ("face", "body") for role in FILE_ROLES}
    names = {"face_texture", "body_texture", "face_gender", "body_gender", "adjust_space"}
    assert set(full) - set(lean) == names | files
    for key, value in lean.items():
        np.testing.assert_array_equal(value, full[key])
    # what the recipe columns take instead: the index's strings at the chosen rows
    np.testing.assert_array_equal(index.ids[lean["face_row"]], full["face_texture"])


def test_a_failing_shard_end_is_raised_and_leaves_no_manifest(default_lib, tmp_path, monkeypatch):
    """A shard's end (footer, rename, sha256) runs on a thread while the next shard is composed;
    its error is still the run's, and the folder has no manifest."""
    import assetkit.recipes.shards as shards
    from assetkit.errors import AssetkitError, UnreadableFile
    from assetkit.recipes.shards import read_manifest

    real = shards.sha256_file

    def failing(path):
        if path.name.startswith("shard-00000"):
            raise UnreadableFile("cannot hash", path=path)
        return real(path)

    monkeypatch.setattr(shards, "sha256_file", failing)
    with pytest.raises(UnreadableFile, match="cannot hash"):
        write_recipes(default_lib, RecipeParams(n=300, seed=1, shards=3), tmp_path / "r")
    with pytest.raises(AssetkitError, match="not a recipe folder"):
        read_manifest(tmp_path / "r")


def test_a_failing_rename_at_a_shard_end_stops_the_run(default_lib, tmp_path, monkeypatch):
    """The rename that puts a shard in place runs on the shard-end thread; when it fails (a full
    or read-only disk) the run stops with an error naming the shard (not its temp name), its
    temp file is removed and no manifest is written."""
    import threading

    from typer.testing import CliRunner

    from assetkit.cli import app
    from assetkit.errors import AssetkitError
    from assetkit.recipes.shards import read_manifest

    real = os.replace
    renamed: list[tuple[str, str]] = []  # (thread name, target) of each shard rename

    def failing(src, dst, *a, **k):
        name = Path(dst).name
        if name.startswith("shard-"):
            renamed.append((threading.current_thread().name, name))
            if name == "shard-00001-of-00003.parquet":
                raise OSError(28, "No space left on device", str(src), None, str(dst))
        return real(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", failing)
    out = tmp_path / "r"
    with pytest.raises(OSError, match="No space left on device"):
        write_recipes(default_lib, RecipeParams(n=300, seed=1, shards=3), out)
    failed = [t for t, n in renamed if n == "shard-00001-of-00003.parquet"]
    assert len(failed) == 1 and failed[0].startswith("assetkit-shard-end")  # the error crossed threads
    # shard 2, composed while shard 1's end ran, is closed whole; nothing under a temp name, no manifest
    assert sorted(p.name for p in out.iterdir()) == ["shard-00000-of-00003.parquet", "shard-00002-of-00003.parquet"]
    with pytest.raises(AssetkitError, match="not a recipe folder"):
        read_manifest(out)

    renamed.clear()
    cli_out = tmp_path / "cli"
    res = CliRunner().invoke(
        app,
        [
            "sample",
            "--library",
            str(default_lib.root),
            "--n",
            "300",
            "--seed",
            "1",
            "--shards",
            "3",
            "--out",
            str(cli_out),
        ],
    )
    assert res.exit_code == 2, res.output
    assert f"error: {cli_out / 'shard-00001-of-00003.parquet'}: No space left on device" in res.stderr  # not the temp
    assert "Traceback" not in res.stderr
    assert not [p.name for p in cli_out.iterdir() if p.name.startswith(".tmp-") or p.name == "manifest.json"]


def test_shard_ends_wait_for_each_other(default_lib, tmp_path, monkeypatch):
    """At most one shard's end is in flight while later shards are composed (each queued end
    would hold an open writer), and an end that fails stops the run: shards two or more
    after it are never composed."""
    import threading
    import time

    import assetkit.recipes.shards as shards
    from assetkit.errors import UnreadableFile

    real_rows = shards._shard_rows
    state = {"open": 0, "most": 0, "composed": []}  # open: shards composed whose end has not finished
    lock = threading.Lock()

    def counted_rows(job, *a, **k):
        state["composed"].append(job.index)
        finish = real_rows(job, *a, **k)
        with lock:
            state["open"] += 1
            state["most"] = max(state["most"], state["open"])

        def slow_finish():
            time.sleep(0.05)  # an end slower than composing the next (tiny) shard
            try:
                result = finish()
                if job.index == 1 and state.get("fail"):  # e.g. its sha256 read fails
                    raise UnreadableFile("disk went away", path=tmp_path)
                return result
            finally:
                with lock:
                    state["open"] -= 1

        return slow_finish

    monkeypatch.setattr(shards, "_shard_rows", counted_rows)
    write_recipes(default_lib, RecipeParams(n=60, seed=3, shards=12), tmp_path / "ok")
    # the one being composed and the previous one's end; queued ends would make it up to 12
    assert state["composed"] == list(range(12)) and state["most"] == 2

    state.update(composed=[], fail=True)
    with pytest.raises(UnreadableFile, match="disk went away"):
        write_recipes(default_lib, RecipeParams(n=60, seed=3, shards=12), tmp_path / "bad")
    assert state["composed"] == [0, 1, 2]  # shard 1's end failed while shard 2 was composed
    assert not [p for p in (tmp_path / "bad").iterdir() if p.name.startswith(".tmp-")]


@pytest.mark.parametrize("method", ["other_columns", "pose_columns"])
def test_a_failing_part_on_a_composing_thread_is_the_runs_error(default_lib, tmp_path, monkeypatch, method):
    """An error in a part composed on a worker thread ends the run with that error: no shard
    left half-written under a temp name, no manifest."""
    from assetkit.errors import AssetkitError, UnreadableFile
    from assetkit.recipes.shards import read_manifest

    real = getattr(RecipeSampler, method)

    def failing(self, start, stop):
        if start >= 8192:  # a later part of the first chunk, composed beside the others
            raise UnreadableFile("frame store went away", path=tmp_path)
        return real(self, start, stop)

    monkeypatch.setattr(RecipeSampler, method, failing)
    out = tmp_path / "r"
    with pytest.raises(UnreadableFile, match="frame store went away"):
        write_recipes(default_lib, RecipeParams(n=20_000, seed=2, shards=2), out)
    assert not [p.name for p in out.iterdir() if p.name.startswith(".tmp-")]
    with pytest.raises(AssetkitError, match="not a recipe folder"):
        read_manifest(out)


def test_tune_for_chunks():
    """In a child process: the settings last for the rest of the process they are made in."""
    code = (
        "import os\n"
        "from assetkit.malloc import tune_for_chunks\n"
        "try:\n"
        "    glibc = bool(os.confstr('CS_GNU_LIBC_VERSION'))\n"
        "except (ValueError, OSError):\n"
        "    glibc = False\n"
        "assert tune_for_chunks() is glibc  # applied exactly where the C library is glibc\n"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
