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

import json
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_text
from ..errors import AssetkitWarning
from ..hashing import sha256_file
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from ..safe_io import check_output_dir
from ..schema import RECIPES_READABLE, TABLE_SCHEMA_VERSIONS
from ..tables import BackgroundWrites, TableWriter, path_columns, table_metadata
from ..version import __version__
from .compose import RecipeSampler
from .params import RecipeParams

CHUNK_ROWS = 1 << 15
SHARD_NAME = re.compile(r"shard-\d+-of-\d+\.(parquet|usdc)")  # only files this module writes
PART_SUFFIX = ".manifest.json"  # one shard's part of the manifest (sample --shard-index)
PART_NAME = re.compile(r"shard-\d+-of-\d+\.manifest\.json")
MANIFEST = "manifest.json"
TABLE = "recipes"


def plan_shards(identities: int, frames_per_identity: int, n: int, shards: int) -> list[tuple[int, int, int, int]]:
    """``[(first identity, stop identity, first row, stop row)]`` of each shard."""
    out = []
    for k in range(shards):
        i0, i1 = k * identities // shards, (k + 1) * identities // shards
        out.append((i0, i1, i0 * frames_per_identity, min(i1 * frames_per_identity, n)))
    return out


@dataclass
class RecipeResult:
    out_dir: Path
    manifest: dict

    def to_dict(self) -> dict:
        return {"out_dir": str(self.out_dir), "manifest": self.manifest}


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


def shard_name(k: int, shards: int) -> str:
    width = max(5, len(str(shards)))
    return f"shard-{k:0{width}d}-of-{shards:0{width}d}"


def _write_shard(job: ShardJob, sampler: RecipeSampler | None = None, task=None, prims=None) -> tuple[dict, dict]:
    """Write shard ``job.index`` (Parquet, atomically; its USD layer with ``job.usd``) and return
    its manifest entry and its counts. ``sampler``: the committer's, when run in-process; a
    worker builds its own from the library (the same rows: sampling is a function of the
    library, the parameters and the row index)."""
    params = job.params
    library = Library(Path(job.library_root), embedded=job.embedded)
    if sampler is None:
        sampler = RecipeSampler(library, params, NULL_PROGRESS)
    out_dir = Path(job.out_dir)
    i0, i1, r0, r1 = plan_shards(params.identities, params.frames_per_identity, params.n, params.shards)[job.index]
    name = shard_name(job.index, params.shards)
    path = out_dir / f"{name}.parquet"
    counts = _zero_counts()
    with TableWriter(path, sampler.schema(), "parquet") as writer:
        with BackgroundWrites(writer) as background:  # row groups encoded while the next chunk is drawn
            for a in range(r0, r1, CHUNK_ROWS):
                table = sampler.rows(a, min(a + CHUNK_ROWS, r1))
                _count(table, counts)
                background.write(table)
                if task is not None:
                    task.advance(table.num_rows)
        writer.finish(
            table_metadata(
                table=TABLE,
                schema_version=TABLE_SCHEMA_VERSIONS[TABLE],
                parameters=params.to_dict(),
                seed=params.seed,
                library_content_hash=job.library_content_hash,
                extra={
                    "shard": {"index": job.index, "of": params.shards, "rows": [r0, r1], "identities": [i0, i1]},
                    **sampler.metadata(),
                },
            )
        )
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


def recipes_table(
    library: Library, params: RecipeParams, sampler: RecipeSampler | None = None, progress: ProgressSink | None = None
):
    """All ``params.n`` rows in one ``pyarrow.Table`` (the shards' columns), provenance in its
    schema metadata as a shard carries it, without the ``shard`` entry."""
    params.validate()
    sampler = sampler or RecipeSampler(library, params)
    progress = progress or NULL_PROGRESS
    with (
        TableWriter(None, sampler.schema()) as writer,
        progress.task("recipe rows", total=params.n, unit="rows") as task,
    ):
        for a in range(0, params.n, CHUNK_ROWS):
            table = sampler.rows(a, min(a + CHUNK_ROWS, params.n))
            writer.write(table)
            task.advance(table.num_rows)
        writer.finish(
            table_metadata(
                table=TABLE,
                schema_version=TABLE_SCHEMA_VERSIONS[TABLE],
                parameters=params.to_dict(),
                seed=params.seed,
                library_content_hash=library.content_hash(),
                extra=sampler.metadata(),
            )
        )
    return writer.table


def _zero_counts() -> dict:
    return {"gender": {g: 0 for g in ("male", "female", "neutral")}, "within_bound": 0}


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
) -> RecipeResult:
    """Sample ``params.n`` recipe rows into ``out_dir`` (shards + manifest); returns the manifest.

    ``client``: a ``distributed.Client`` (:mod:`assetkit.cluster`): each shard is one task, the
    workers write the shard files, this process writes the manifest. ``shard_index``: write
    shard ``I`` of ``params.shards`` alone, with its part of the manifest
    (``shard-I-of-K.manifest.json``) instead of ``manifest.json``; once every shard is written
    (by a batch system's array job, say), :func:`merge_manifest` assembles the manifest. Every
    way gives the same bytes.
    """
    from ..cluster import map_ordered

    params.validate()
    if shard_index is not None and not 0 <= shard_index < params.shards:
        from ..errors import BadArgument

        raise BadArgument(
            f"--shard-index must be in 0..{params.shards - 1} (--shards {params.shards}), got {shard_index}"
        )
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
        with progress.task("recipe rows", total=params.n, unit="rows") as task:
            results = [_write_shard(job, sampler, task, prims) for job in jobs]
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
        part_path = out_dir / f"{shard_name(shard_index, params.shards)}{PART_SUFFIX}"
        atomic_write_text(part_path, _dumps(manifest))
        return RecipeResult(out_dir, manifest)
    _commit_manifest(out_dir, manifest)
    return RecipeResult(out_dir, manifest)


def _dumps(manifest: dict) -> str:
    return json.dumps(manifest, sort_keys=True, indent=1, allow_nan=False) + "\n"


def _commit_manifest(out_dir: Path, manifest: dict) -> None:
    """Write ``manifest.json`` (the commit point), then remove shard files and shard manifests
    of earlier runs that it does not list."""
    entries = manifest["shards"]
    atomic_write_text(out_dir / MANIFEST, _dumps(manifest))
    keep = {e["file"] for e in entries} | {e["usd"]["file"] for e in entries if "usd" in e}
    for stale in out_dir.iterdir():
        if (SHARD_NAME.fullmatch(stale.name) and stale.name not in keep) or PART_NAME.fullmatch(stale.name):
            stale.unlink()


def merge_manifest(out_dir: str | Path) -> RecipeResult:
    """Assemble ``manifest.json`` from the shard manifests ``sample --shard-index`` wrote.

    Every shard 0..K-1 must be there exactly once, written from the same library, parameters
    and assetkit version; the result is byte-identical to a single run's manifest. Raises
    :class:`~assetkit.errors.BadManifest` naming what is missing or disagrees.
    """
    from ..errors import BadManifest

    out_dir = Path(out_dir)
    parts = sorted(p for p in out_dir.iterdir() if PART_NAME.fullmatch(p.name)) if out_dir.is_dir() else []
    if not parts:
        raise BadManifest(
            f"no shard manifests (*{PART_SUFFIX}) to merge; run `assetkit sample --shard-index`", path=out_dir
        )
    loaded = []
    for p in parts:
        m = read_manifest_file(p)
        if len(m.get("shards") or []) != 1:
            raise BadManifest("a shard manifest lists exactly one shard", path=p)
        loaded.append((p, m))
    first_path, first = loaded[0]
    same = {k: v for k, v in first.items() if k not in ("shards", "counts")}
    shards = first["parameters"].get("shards")
    plan_index = {rows: k for k, rows in enumerate(_plans(first))}
    by_index: dict[int, tuple[Path, dict]] = {}
    for p, m in loaded:
        diff = sorted(k for k in set(same) | set(m) if k not in ("shards", "counts") and m.get(k) != same.get(k))
        if diff:
            raise BadManifest(f"shard manifest disagrees with {first_path.name} on {', '.join(diff)}", path=p)
        index = plan_index.get(tuple(m["shards"][0].get("rows") or ()))
        if index is None:
            raise BadManifest(f"shard rows {m['shards'][0].get('rows')} are not one of the {shards} planned", path=p)
        if index in by_index:
            raise BadManifest(f"shard {index} is there twice ({by_index[index][0].name})", path=p)
        by_index[index] = (p, m)
    missing = [k for k in range(shards) if k not in by_index]
    if missing:
        raise BadManifest(f"shards {missing} of {shards} are not written yet", path=out_dir)
    counts = _zero_counts()
    entries = []
    for k in range(shards):
        p, m = by_index[k]
        entry = m["shards"][0]
        if not (out_dir / entry["file"]).is_file() or sha256_file(out_dir / entry["file"]) != entry["sha256"]:
            raise BadManifest(f"shard file {entry['file']} is missing or differs from its manifest", path=p)
        _add_counts(counts, m["counts"])
        entries.append(entry)
    manifest = {**same, "counts": counts, "shards": entries}
    _commit_manifest(out_dir, manifest)
    return RecipeResult(out_dir, manifest)


def _plans(manifest: dict) -> list[tuple[int, int]]:
    return [
        (r0, r1)
        for _, _, r0, r1 in plan_shards(
            manifest["identities"], manifest["frames_per_identity"], manifest["rows"], manifest["parameters"]["shards"]
        )
    ]


def _count(table, counts: dict) -> None:
    g = np.asarray(table.column("gender").to_numpy(zero_copy_only=False))
    first = np.asarray(table.column("frame_in_identity")) == 0
    for name in counts["gender"]:
        counts["gender"][name] += int(np.count_nonzero(first & (g == name)))  # identities, not rows
    counts["within_bound"] += int(np.count_nonzero(np.asarray(table.column("skin_within_bound"))))


def read_manifest(out_dir: str | Path) -> dict:
    """The manifest of a recipe folder (checks its table kind and schema version)."""
    return read_manifest_file(Path(out_dir) / MANIFEST)


def read_manifest_file(path: Path) -> dict:
    """A manifest (or a shard's part of one), its table kind and schema version checked."""
    from ..errors import UnreadableFile
    from ..schema import check_version

    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise UnreadableFile("no manifest.json: not a recipe folder (or its write did not finish)", path=path) from None
    except (OSError, ValueError) as exc:
        raise UnreadableFile(f"manifest is unreadable ({exc})", path=path) from None
    if not isinstance(manifest, dict):
        raise UnreadableFile(f"manifest holds a JSON {type(manifest).__name__}, not an object", path=path)
    if manifest.get("table") != TABLE:
        raise UnreadableFile(f"manifest is of table {manifest.get('table')!r}, not {TABLE!r}", path=path)
    check_version(manifest.get("schema_version"), RECIPES_READABLE, "recipe manifest", str(path))
    return manifest


def asset_root(out_dir: str | Path, manifest: dict) -> Path:
    """The folder a recipe folder's path columns are relative to (see the module docstring)."""
    root = Path(manifest["asset_root"])
    return root if root.is_absolute() else Path(out_dir) / root


def resolve_path(out_dir: str | Path, manifest: dict, value: str) -> Path:
    """The file a path-column ``value`` of the recipes in ``out_dir`` names."""
    return asset_root(out_dir, manifest) / value
