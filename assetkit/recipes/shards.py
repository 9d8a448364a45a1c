"""Writing render recipes as K Parquet shards plus ``manifest.json``.

Shards split the identities into K contiguous, near-equal ranges (``floor(k * I / K)``), so no
row straddles two shards and an identity's frames stay in one. Each shard is written to a temp
file and renamed; the manifest is written last, so a folder with a manifest is complete.
Shards of an earlier run that the new manifest does not list are removed after it is written.

``manifest.json`` (keys sorted): ``table``, ``schema_version``, ``assetkit_version``,
``library_content_hash``, ``parameters``, ``seed``, ``rows``, ``identities``,
``frames_per_identity``, ``columns``, ``metadata`` (the samplers' provenance), ``asset_root``
and ``path_columns`` (below) and ``shards``:
``[{file, rows: [start, stop), identities: [start, stop), sha256, bytes, usd?: {file, sha256}}]``;
with USD shards, ``assets.usda`` beside them is the layer their references go through
(:func:`assetkit.recipes.usd_shard.write_assets_layer`).

**Path columns** (``path_columns``: the columns declared with :func:`assetkit.tables.path_field`:
``skin_{face,body}_{albedo,normal,displacement,bump,mask}``, ``outfit_<slot>_<role>``) hold, per
row, a file a renderer needs, as a POSIX path relative to ``asset_root`` (null or ``""``: none).
``asset_root`` is the library's absolute root for ``assetkit sample``'s output; a relative
``asset_root`` (a bundle's ``".."``) is relative to the folder holding the manifest. So a path
resolves as ``(manifest folder / asset_root / value)``; :func:`resolve_path` does exactly that.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from contextlib import ExitStack, suppress
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..arrow_arrays import system_pool, to_numpy
from ..errors import AssetkitWarning, BadArgument, ClusterError
from ..hashing import sha256_file
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from ..safe_io import check_output_dir
from ..schema import RECIPES_READABLE, TABLE_SCHEMA_VERSIONS
from ..sharding import (
    MANIFEST,
    ShardedTable,
    ShardsResult,
    check_shard_index,
    commit_manifest,
    read_manifest_json,
    shard_name,
    write_part,
)
from ..tables import BackgroundWrites, TableWriter, path_columns, table_metadata
from ..version import __version__
from .compose import GENDERS, RecipeSampler
from .params import RecipeParams
from .pipeline import chunk_tables

TABLE = "recipes"


def plan_shards(identities: int, frames_per_identity: int, n: int, shards: int) -> list[tuple[int, int, int, int]]:
    """``[(first identity, stop identity, first row, stop row)]`` of each shard."""
    out = []
    for k in range(shards):
        i0, i1 = k * identities // shards, (k + 1) * identities // shards
        out.append((i0, i1, i0 * frames_per_identity, min(i1 * frames_per_identity, n)))
    return out


def recipes_table_metadata(sampler: RecipeSampler, params: RecipeParams, library_content_hash: str, **extra) -> dict:
    """The provenance a recipe table (or shard) records: parameters, seed, library hash and the
    sampler's metadata (``extra``: more keys, e.g. a shard's place)."""
    return table_metadata(
        table=TABLE,
        schema_version=TABLE_SCHEMA_VERSIONS[TABLE],
        parameters=params.to_dict(),
        seed=params.seed,
        library_content_hash=library_content_hash,
        extra={**extra, **sampler.metadata()},
    )


class RecipeResult(ShardsResult):
    """What :func:`write_recipes` wrote: the folder and the manifest (or one shard's part)."""


@dataclass(frozen=True)
class ShardJob:
    """What a worker needs to write shard ``index``: plain values only (it is pickled)."""

    library_root: str
    embedded: bool
    params: RecipeParams
    out_dir: str
    index: int
    usd: bool
    library_content_hash: str


def _write_shard(job: ShardJob, sampler: RecipeSampler | None = None, task=None, prims=None) -> tuple[dict, dict]:
    """Write shard ``job.index`` (Parquet, atomically; its USD layer with ``job.usd``) and return
    its manifest entry and its counts. ``sampler``: the committer's, when run in-process; a
    worker builds its own from the library (the same rows: sampling is a function of the
    library, the parameters and the row index)."""
    with system_pool():
        return _shard_rows(job, sampler, task, prims)()


_WORKER_SAMPLER: list = []  # [(key, RecipeSampler)]: the last one a worker process built


def _worker_sampler(job: ShardJob) -> RecipeSampler:
    """The samplers of a worker process (a Dask worker, a local shard process) for ``job``:
    built for its first shard, reused for the next ones of the same run (same library, content
    and parameters), as the one process of an in-process run reuses its own."""
    import json

    key = (job.library_root, job.embedded, job.library_content_hash, json.dumps(job.params.to_dict(), sort_keys=True))
    if not (_WORKER_SAMPLER and _WORKER_SAMPLER[0][0] == key):
        library = Library(Path(job.library_root), embedded=job.embedded)
        _WORKER_SAMPLER[:] = [(key, RecipeSampler(library, job.params, NULL_PROGRESS))]
    return _WORKER_SAMPLER[0][1]


def _shard_rows(job: ShardJob, sampler: RecipeSampler | None = None, task=None, prims=None) -> Callable[[], tuple]:
    """Compose and queue every row group of shard ``job.index``; returns the rest of
    :func:`_write_shard` — waiting for the last row groups, the footer, the atomic rename (with
    its fsync) and the file's sha256 — as a function, which an in-process run of several shards
    calls on another thread while the next shard is composed."""
    params = job.params
    library = Library(Path(job.library_root), embedded=job.embedded)
    if sampler is None:
        sampler = _worker_sampler(job)
    out_dir = Path(job.out_dir)
    i0, i1, r0, r1 = plan_shards(params.identities, params.frames_per_identity, params.n, params.shards)[job.index]
    name = shard_name(job.index, params.shards)
    path = out_dir / f"{name}.parquet"
    counts = _zero_counts()
    stack = ExitStack()
    with stack:  # left open on success: the returned function closes it
        writer = stack.enter_context(TableWriter(path, sampler.schema(), "parquet"))
        background = stack.enter_context(BackgroundWrites(writer))  # row groups encoded while the next is drawn
        for table in chunk_tables(sampler, r0, r1):  # composed on worker threads, in row order
            _count(table, sampler.genders, counts)
            background.write(table)
            if task is not None:
                task.advance(table.num_rows)
        shard = {"index": job.index, "of": params.shards, "rows": [r0, r1], "identities": [i0, i1]}
        writer.finish(recipes_table_metadata(sampler, params, job.library_content_hash, shard=shard))
        stack = stack.pop_all()

    def finish() -> tuple[dict, dict]:
        stack.close()  # the last row groups, the footer, fsync and rename (tables.TableWriter)
        entry = {
            "file": path.name,
            "rows": [r0, r1],
            "identities": [i0, i1],
            "sha256": sha256_file(path),
            "bytes": path.stat().st_size,
        }
        if job.usd:
            from .usd_shard import AssetPrims, write_usd_shard

            upath = out_dir / f"{name}.usdc"
            write_usd_shard(library, path, upath, prims if prims is not None else AssetPrims(library))
            entry["usd"] = {"file": upath.name, "sha256": sha256_file(upath)}
        return entry, counts

    return finish


def _write_shards_here(jobs: list[ShardJob], sampler: RecipeSampler, task, prims) -> list[tuple[dict, dict]]:
    """:func:`_write_shard` for each job in this process, in order; each shard's end (the last
    row groups, fsync, sha256: about a second for a 1.25 M-row shard, mostly waiting) runs on a
    thread while the next shard is composed. The USD layers are written one shard at a time.

    At most one end is in flight: shard k's end is handed over only once shard k-1's has
    finished. Queued ends would each hold an open writer (a file, a thread) when ends are
    slower than composing (many small shards, a slow disk), and an end's error would surface
    only after every later shard was composed; this way it stops the run one shard later."""
    from concurrent.futures import Future, ThreadPoolExecutor

    with system_pool(), ThreadPoolExecutor(1, thread_name_prefix="assetkit-shard-end") as ends:
        done: list[tuple[dict, dict]] = []
        pending: Future | None = None
        for job in jobs:
            finish = _shard_rows(job, sampler, task, prims)
            if pending is not None:
                try:
                    done.append(pending.result())
                except BaseException:
                    with suppress(Exception):  # the run's error is the earlier end's
                        finish()  # close the shard just composed: written whole, or its temp removed
                    raise
            pending = ends.submit(finish)
            if job.usd:  # pxr on one thread at a time
                done.append(pending.result())
                pending = None
        if pending is not None:
            done.append(pending.result())
        return done


# A process starts in ~1 s (interpreter, imports, its own samplers): worth it for shards of at
# least this many rows (a 1.25 M-row shard takes ~25 s to write on one core).
PROCESS_MIN_ROWS = 250_000


def check_processes(processes: int | str | None, cluster: bool) -> None:
    """Refuse a ``processes`` that is not an integer >= 1, ``"auto"`` or None (the command's
    default), and one asked for beside a Dask cluster (``cluster``), whose workers write the shards."""
    if processes not in ("auto", None) and (
        isinstance(processes, bool) or not isinstance(processes, int) or processes < 1
    ):
        raise BadArgument(f"--processes must be an integer >= 1 or 'auto', got {processes!r}")
    if cluster and processes not in (1, "auto", None):
        raise BadArgument("--processes is for a run on this machine; with a Dask cluster its workers write the shards")


def local_processes(processes: int | str, jobs: list[ShardJob], params: RecipeParams) -> int:
    """How many processes write ``jobs`` at once on this machine: ``processes`` if an integer
    (1: this process alone); ``"auto"``: one per core (at most one per shard) when the shards
    have at least :data:`PROCESS_MIN_ROWS` rows each and no USD layers, else 1."""
    check_processes(processes, cluster=False)
    if processes != "auto":
        return min(int(processes), max(1, len(jobs)))
    if len(jobs) < 2 or any(j.usd for j in jobs) or params.n // params.shards < PROCESS_MIN_ROWS:
        return 1
    return min(len(jobs), _cores())


def _cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _start_process() -> None:
    """A shard-writing process's start: Arrow's system pool, as ``assetkit sample`` sets it
    (:func:`assetkit.arrow_arrays.prefer_system_pool`), before pyarrow loads. Not
    :mod:`assetkit.malloc`'s settings: for shards this large their page faults cost more than
    their memory saves (10 M rows in 8 shards on 2 processes: 94.8 s with them, 86.1 s without,
    and 92.0 s with one composing thread per process instead of two)."""
    from ..arrow_arrays import prefer_system_pool

    prefer_system_pool()
    _end_with_parent()


# How long a shard process whose parent died waits for its interrupted shard to clean up.
ORPHAN_GRACE_S = 10.0


def _end_with_parent() -> None:
    """Make this (spawned) process end when its parent does, even if the parent was killed
    with no chance to stop it (SIGKILL, the OOM killer): a thread waits on the parent's
    sentinel, then interrupts the shard being written (its temp file is removed as on Ctrl-C)
    and, should that not end the process within :data:`ORPHAN_GRACE_S`, exits."""
    import _thread
    import multiprocessing
    import threading
    from multiprocessing.connection import wait

    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch() -> None:
        wait([parent.sentinel])
        _thread.interrupt_main()
        threading.Event().wait(ORPHAN_GRACE_S)
        os._exit(1)

    threading.Thread(target=watch, name="assetkit-parent-watch", daemon=True).start()


def _write_shards_in_processes(jobs: list[ShardJob], processes: int, task) -> list[tuple[dict, dict]]:
    """:func:`_write_shard` for each job, ``processes`` of them at once, each in a fresh process
    (``spawn``: nothing of this process's threads or locks is inherited) that builds its own
    samplers, as a Dask worker does; results in job order. The bytes are those of an in-process
    run. An error in a shard stops the run: no further shard is started, those being written
    finish, and the error is raised here. If a process dies, the pool ends the others and their
    temp files are removed. Either way no manifest is written."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")
    results: dict[int, tuple[dict, dict]] = {}
    broken: BrokenProcessPool | None = None
    with ProcessPoolExecutor(processes, mp_context=ctx, initializer=_start_process) as pool:
        # No more jobs handed over than there are processes: a job queued behind the running
        # ones could not be cancelled, and after a Ctrl-C would still be written whole.
        todo = list(range(len(jobs)))[::-1]
        running: dict[Future, int] = {}
        try:
            while todo or running:
                while todo and len(running) < processes:
                    k = todo.pop()
                    running[pool.submit(_write_shard, jobs[k])] = k
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in finished:
                    k = running.pop(future)
                    results[k] = future.result()
                    task.advance(results[k][0]["rows"][1] - results[k][0]["rows"][0])
        except BrokenProcessPool as exc:
            broken = exc
    if broken is not None:
        # The pool ended the other processes at once (now joined): their temp shards stayed.
        for k, job in enumerate(jobs):
            if k not in results:
                _remove_temps(job)
        raise ClusterError(
            "a process writing recipe shards died (killed, out of memory, or failed to start: a script "
            'that asks for processes needs the `if __name__ == "__main__":` guard); no manifest was '
            "written. Re-run, with --processes 1 to write the shards in this process"
        ) from broken
    return [results[k] for k in range(len(jobs))]


def _remove_temps(job: ShardJob) -> None:
    """Remove the temp files of shard ``job.index`` (a writer ended without its cleanup)."""
    from ..atomic import TEMP_PREFIX

    name = shard_name(job.index, job.params.shards)
    for path in Path(job.out_dir).glob(f"{TEMP_PREFIX}{name}-*"):
        path.unlink(missing_ok=True)


def recipes_table(
    library: Library, params: RecipeParams, sampler: RecipeSampler | None = None, progress: ProgressSink | None = None
):
    """All ``params.n`` rows in one ``pyarrow.Table`` (the shards' columns), provenance in its
    schema metadata as a shard carries it, without the ``shard`` entry."""
    params.validate()
    sampler = sampler or RecipeSampler(library, params)
    progress = progress or NULL_PROGRESS
    with (
        system_pool(),
        TableWriter(None, sampler.schema()) as writer,
        progress.task("recipe rows", total=params.n, unit="rows") as task,
    ):
        for table in chunk_tables(sampler, 0, params.n):
            writer.write(table)
            task.advance(table.num_rows)
        writer.finish(recipes_table_metadata(sampler, params, library.content_hash()))
    return writer.table


def _zero_counts() -> dict:
    return {"gender": {g: 0 for g in GENDERS}, "within_bound": 0}


def _add_counts(total: dict, part: dict) -> None:
    for g, v in part["gender"].items():
        total["gender"][g] += v
    total["within_bound"] += part["within_bound"]


def write_recipes(
    library: Library,
    params: RecipeParams,
    out_dir: str | Path,
    *,
    usd: bool = False,
    progress: ProgressSink = NULL_PROGRESS,
    client=None,
    shard_index: int | None = None,
    processes: int | str = 1,
) -> RecipeResult:
    """Sample ``params.n`` recipe rows into ``out_dir`` (shards + manifest); returns the manifest.

    ``client``: a ``distributed.Client`` (:mod:`assetkit.cluster`): each shard is one task, the
    workers write the shard files, this process writes the manifest. ``shard_index``: write
    shard ``I`` of ``params.shards`` alone, with its part of the manifest
    (``shard-I-of-K.manifest.json``) instead of ``manifest.json``; once every shard is written
    (by a batch system's array job, say), :func:`assetkit.api.merge_manifest` assembles the manifest.
    ``processes``: without a client, how many local processes write shards at once (1: all in
    this process; ``"auto"``, the command's default: one per core for shards of 250,000 rows or
    more, :func:`local_processes`). They are started with ``spawn``, so a script calling this
    with ``processes`` > 1 needs the ``if __name__ == "__main__":`` guard, as with Dask's
    ``LocalCluster``. Every way gives the same bytes.
    """
    from ..cluster import map_ordered

    params.validate()
    check_shard_index(shard_index, params.shards)
    check_processes(processes, cluster=client is not None)  # before anything in out_dir changes
    out_dir = Path(out_dir)
    check_output_dir(out_dir)  # it receives the shards and manifest.json
    out_dir.mkdir(parents=True, exist_ok=True)
    sampler = RecipeSampler(library, params, progress)  # fits pose classes here, once, if needed
    if shard_index is None:
        # An earlier run's manifest must not describe shards this run is about to overwrite:
        # until the new manifest is written, the folder has none (and so reads as incomplete).
        (out_dir / MANIFEST).unlink(missing_ok=True)
    for msg in sampler.pose.notes:
        warnings.warn(msg, AssetkitWarning, stacklevel=2)
    lib_hash = library.content_hash()
    indices = [shard_index] if shard_index is not None else list(range(params.shards))
    jobs = [ShardJob(str(library.root), library.embedded, params, str(out_dir), k, usd, lib_hash) for k in indices]
    prims = None
    if usd:
        from .usd_shard import AssetPrims, write_assets_layer

        prims = AssetPrims(library)
        write_assets_layer(library, out_dir)  # the one layer every shard's USD references
    if client is None:
        procs = local_processes(processes, jobs, params)
        with progress.task("recipe rows", total=params.n, unit="rows") as task:
            if procs > 1:
                results = _write_shards_in_processes(jobs, procs, task)
            else:
                results = _write_shards_here(jobs, sampler, task, prims)
    else:
        results = map_ordered(client, _write_shard, jobs, progress=progress, what="recipe shards", unit="shard")
    counts = _zero_counts()
    for _, part in results:
        _add_counts(counts, part)
    manifest = {
        "table": TABLE,
        "schema_version": TABLE_SCHEMA_VERSIONS[TABLE],
        "assetkit_version": __version__,
        "library_content_hash": lib_hash,
        "parameters": params.to_dict(),
        "seed": params.seed,
        "rows": params.n,
        "identities": params.identities,
        "frames_per_identity": params.frames_per_identity,
        "columns": sampler.schema().names,
        "asset_root": str(library.root.absolute()),
        "path_columns": path_columns(sampler.schema()),
        "metadata": sampler.metadata(),
        "counts": counts,
        "shards": [entry for entry, _ in results],
    }
    if shard_index is not None:
        write_part(out_dir, shard_index, params.shards, manifest)
        return RecipeResult(out_dir, manifest)
    commit_manifest(out_dir, manifest)
    return RecipeResult(out_dir, manifest)


def _plans(manifest: dict) -> list[tuple[int, int]]:
    return [
        (r0, r1)
        for _, _, r0, r1 in plan_shards(
            manifest["identities"], manifest["frames_per_identity"], manifest["rows"], manifest["parameters"]["shards"]
        )
    ]


def _count(table, genders: np.ndarray, counts: dict) -> None:
    """Add ``table``'s identities per gender (those whose first frame it holds; ``genders`` the
    sampler's code per identity) and its rows within the skin bound to ``counts``."""
    first = to_numpy(table.column("frame_in_identity")) == 0
    codes = genders[to_numpy(table.column("identity_id"))[first]]
    per_code = np.bincount(codes, minlength=len(GENDERS))
    for code, name in enumerate(GENDERS):
        counts["gender"][name] += int(per_code[code])  # identities, not rows
    counts["within_bound"] += int(np.count_nonzero(to_numpy(table.column("skin_within_bound"))))


def read_manifest(out_dir: str | Path) -> dict:
    """The manifest of a recipe folder (checks its table kind and schema version)."""
    return read_manifest_file(Path(out_dir) / MANIFEST)


def read_manifest_file(path: Path) -> dict:
    """A manifest (or a shard's part of one), its table kind and schema version checked."""
    return read_manifest_json(path, TABLE, RECIPES_READABLE, "recipe")


def asset_root(out_dir: str | Path, manifest: dict) -> Path:
    """The folder a recipe folder's path columns are relative to (see the module docstring)."""
    root = Path(manifest["asset_root"])
    return root if root.is_absolute() else Path(out_dir) / root


def resolve_path(out_dir: str | Path, manifest: dict, value: str) -> Path:
    """The file a path-column ``value`` of the recipes in ``out_dir`` names."""
    return asset_root(out_dir, manifest) / value


SHARDED = ShardedTable(
    table=TABLE,
    read=read_manifest_file,
    plans=_plans,
    zero_counts=lambda manifest: _zero_counts(),
    add_counts=_add_counts,
    writer="assetkit sample --shard-index I",
    result=RecipeResult,
)
