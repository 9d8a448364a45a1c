"""``sample-poses --shards K``: the pose table as K Parquet shards plus ``manifest.json``.

Shard ``k`` holds rows ``[floor(k n / K), floor((k + 1) n / K))``; a row is a function of the
library, the parameters, the seed and its own index (each decision's stream is advanced to the
row, :func:`assetkit.poses.sample._streams`), so the shards concatenated are the rows of the
one-file table, and a shard is the same bytes whether one run writes all K or a batch system's
array job writes each alone (``--shard-index I``, then ``assetkit merge-manifest``;
:mod:`assetkit.sharding`).

Each shard is a pose table (``table = "poses"``) whose metadata adds ``shard``
(``{index, of, rows}``) and counts its own rows. ``manifest.json`` (keys sorted): ``table``,
``schema_version``, ``assetkit_version``, ``library_content_hash``, ``parameters``, ``seed``,
``rows``, ``shard_count``, ``columns``, ``metadata`` (the sampler's provenance, as a one-file
table records it), ``counts`` (``per_class``, ``per_dataset``: all rows) and ``shards``:
``[{file, rows: [start, stop), sha256, bytes}]``.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

from ..errors import AssetkitWarning, BadArgument
from ..hashing import sha256_file
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from ..safe_io import check_output_dir
from ..schema import TABLE_SCHEMA_VERSIONS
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
from ..tables import TableWriter
from ..version import __version__
from .sample import PoseSampleParams, PoseSampler, counts_by_name, pose_table_metadata, write_rows

TABLE = "poses"
MAX_SHARDS = 100_000


def plan_shards(n: int, shards: int) -> list[tuple[int, int]]:
    """``[(first row, stop row)]`` of each of ``shards`` near-equal contiguous shards of ``n`` rows."""
    return [(k * n // shards, (k + 1) * n // shards) for k in range(shards)]


def check_shards(n: int, shards: int) -> None:
    """``--shards`` an integer in ``1..min(n, MAX_SHARDS)`` (no shard is empty)."""
    if not isinstance(shards, int) or not 1 <= shards <= min(n, MAX_SHARDS):
        raise BadArgument(f"--shards must be an integer in 1..{min(n, MAX_SHARDS):,} (at most --n), got {shards}")


class PoseShardsResult(ShardsResult):
    """What :func:`write_pose_shards` wrote: the folder and the manifest (or one shard's part)."""


@dataclass(frozen=True)
class _ShardJob:
    """What a worker needs to write shard ``index``: plain values only (it is pickled); the
    library is hashed once, by the run, not by each shard."""

    library_root: str
    embedded: bool
    params: PoseSampleParams
    shards: int
    index: int
    out_dir: str
    library_content_hash: str


def _write_shard(job: _ShardJob, sampler: PoseSampler | None = None, task=None) -> tuple[dict, dict]:
    """Write shard ``job.index`` (atomically) and return its manifest entry and its counts
    (``{"per_class", "per_dataset"}``). A worker builds its own sampler (the same rows)."""
    library = Library(Path(job.library_root), embedded=job.embedded)
    params = job.params
    if sampler is None:
        sampler = PoseSampler(library, params)
    r0, r1 = plan_shards(params.n, job.shards)[job.index]
    path = Path(job.out_dir) / f"{shard_name(job.index, job.shards)}.parquet"
    with TableWriter(path, sampler.schema(), "parquet") as writer:
        kc, dc = write_rows(sampler, params, writer, r0, r1, task)
        per_class, per_dataset = counts_by_name(sampler, kc, dc)
        shard = {"index": job.index, "of": job.shards, "rows": [r0, r1]}
        writer.finish(
            pose_table_metadata(job.library_content_hash, sampler, params, per_class, per_dataset, shard=shard)
        )
    entry = {"file": path.name, "rows": [r0, r1], "sha256": sha256_file(path), "bytes": path.stat().st_size}
    return entry, {"per_class": per_class, "per_dataset": per_dataset}


def write_pose_shards(
    library: Library,
    params: PoseSampleParams,
    out_dir: str | Path,
    shards: int,
    *,
    shard_index: int | None = None,
    progress: ProgressSink = NULL_PROGRESS,
    client=None,
) -> PoseShardsResult:
    """Write the pose table of ``params`` as ``shards`` Parquet shards and ``manifest.json``
    into ``out_dir``. ``shard_index``: write shard ``I`` alone with its part of the manifest
    (``shard-I-of-K.manifest.json``); ``assetkit merge-manifest`` assembles the manifest once
    every shard is written. ``client``: one shard per Dask task. Every way, the same bytes."""
    params.validate()
    check_shards(params.n, shards)
    check_shard_index(shard_index, shards)
    out_dir = Path(out_dir)
    check_output_dir(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    sampler = PoseSampler(library, params, progress)  # fits pose classes here, once, if needed
    for msg in sampler.notes:
        warnings.warn(msg, AssetkitWarning, stacklevel=2)
    if shard_index is None:
        # until the new manifest is written the folder has none, so it reads as incomplete
        (out_dir / MANIFEST).unlink(missing_ok=True)
    lib_hash = library.content_hash()
    indices = [shard_index] if shard_index is not None else list(range(shards))
    jobs = [_ShardJob(str(library.root), library.embedded, params, shards, k, str(out_dir), lib_hash) for k in indices]
    if client is None:
        with progress.task("sample poses", total=params.n, unit="rows") as task:
            results = [_write_shard(job, sampler, task) for job in jobs]
    else:
        from ..cluster import map_ordered

        results = map_ordered(client, _write_shard, jobs, progress=progress, what="pose shards", unit="shard")
    counts = SHARDED.zero_counts({"counts": results[0][1]})
    for _, part in results:
        _add_counts(counts, part)
    manifest = {
        "table": TABLE,
        "schema_version": TABLE_SCHEMA_VERSIONS[TABLE],
        "assetkit_version": __version__,
        "library_content_hash": lib_hash,
        "parameters": asdict(params),
        "seed": params.seed,
        "rows": params.n,
        "shard_count": shards,
        "columns": sampler.schema().names,
        "metadata": sampler.metadata(),
        "counts": counts,
        "shards": [entry for entry, _ in results],
    }
    if shard_index is not None:
        write_part(out_dir, shard_index, shards, manifest)
    else:
        commit_manifest(out_dir, manifest)
    return PoseShardsResult(out_dir, manifest)


def read_pose_manifest(path: str | Path) -> dict:
    """A pose-table manifest (or one shard's part), its table kind and schema version checked
    (pose shards are as new as this writer: only its own version is merged)."""
    return read_manifest_json(Path(path), TABLE, frozenset({TABLE_SCHEMA_VERSIONS[TABLE]}), "pose-shard")


def _add_counts(total: dict, part: dict) -> None:
    for group in ("per_class", "per_dataset"):
        for k, v in part[group].items():
            total[group][k] = total[group].get(k, 0) + v


SHARDED = ShardedTable(
    table=TABLE,
    read=read_pose_manifest,
    plans=lambda m: plan_shards(m["rows"], m["shard_count"]),
    zero_counts=lambda m: {g: {k: 0 for k in m["counts"][g]} for g in ("per_class", "per_dataset")},
    add_counts=_add_counts,
    writer="assetkit sample-poses --shard-index I",
    result=PoseShardsResult,
)
