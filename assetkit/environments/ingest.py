"""The environment ingest domain: ``<root>/environments/<name>.<ext>`` (+ ``<name>.json``).

Per map: hash the map and its sidecar (the source hash); a catalogued map with that hash is
unchanged. Otherwise validate the sidecar, decode the map once (header checks first: float
data, RGB, 2:1, size), check every texel (no NaN/Inf/negative), compute the statistics and a
tone-mapped thumbnail, and store the map in a new never-modified version folder (see
:mod:`.paths`). A map with any problem is rejected with its reason and keeps its previously
catalogued version. Maps are processed on ``options.workers`` threads, or on a Dask
cluster's workers (``options.client``, through :mod:`assetkit.staging`); the catalog is
rewritten once at the end (the commit point) and version folders no entry points to are removed.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_folder, fsync_tree, prune_versions
from ..hashing import combine_hashes, sha256_bytes, sha256_file
from ..ingest_types import IngestOptions, Outcome
from ..library import Library
from ..progress import ProgressSink
from ..safe_io import is_disk_full, library_write_error, read_regular_bytes, rejection
from ..staging import catalogued_sha, collect_entries, discover_roots, map_assets
from . import latlong
from .catalog import EnvEntry, read_catalog, write_catalog
from .measure import measure_file
from .paths import DATA, SIDECAR_SUFFIX, SOURCE_FOLDER, THUMBNAIL, is_map_file, version_dir
from .sidecar import read_sidecar

MAX_MAP_BYTES = 4 << 30  # a 16K x 8K float RGBA map is 2 GiB uncompressed


def claims_directory(path: str | Path) -> bool:
    """An environment source folder is named ``environments`` and holds at least one map file."""
    path = Path(path)
    if path.name != SOURCE_FOLDER:
        return False
    try:
        return any(p.is_file() and is_map_file(p) for p in path.iterdir())
    except OSError:
        return False


@dataclass
class _Source:
    path: Path
    name: str
    sidecar: Path


def _discover(root: Path, outcomes: list[Outcome]) -> list[_Source]:
    files = sorted(p for p in root.iterdir() if not p.name.startswith("."))
    maps = [p for p in files if not p.is_dir() and is_map_file(p)]  # special files are rejected, not skipped
    stems = {p.stem for p in maps}
    for p in files:
        if p.is_dir():
            outcomes.append(
                Outcome(str(p), "ignored", message="a folder inside environments/; maps sit directly in it")
            )
        elif p.suffix.lower() == SIDECAR_SUFFIX and p.stem not in stems:
            outcomes.append(Outcome(str(p), "ignored", message=f"sidecar without a map named {p.stem}.exr or .hdr"))
        elif not is_map_file(p) and p.suffix.lower() != SIDECAR_SUFFIX:
            outcomes.append(Outcome(str(p), "ignored", message="not an environment map (.exr or .hdr)"))
    return [_Source(p, p.stem, p.with_suffix(SIDECAR_SUFFIX)) for p in maps]


def _source_hash(src: _Source) -> tuple[str, str, bytes]:
    """(source hash over the map and its sidecar, the map's own hash, the map's bytes as hashed)."""
    data = read_regular_bytes(src.path, MAX_MAP_BYTES, "environment map")
    shas = {src.path.name: sha256_bytes(data)}
    if src.sidecar.exists():
        shas[src.sidecar.name] = sha256_file(src.sidecar)
    return combine_hashes(shas.items()), shas[src.path.name], data


def process_map(
    library: Library, src: _Source, rel_source: str, source_sha: str, data: bytes, map_sha: str, sync: bool = True
) -> EnvEntry:
    """Validate, measure and store one map (``data``: its bytes, as hashed; ``map_sha``: their
    :func:`sha256_bytes`, so they are hashed once); raises an :class:`AssetkitError` if rejected.

    The bytes are written into the version folder first and the map is decoded from that copy,
    so what is checked, measured and catalogued is exactly what was hashed and stored, even if
    the source changes meanwhile (and the file is read from disk once)."""
    sidecar = read_sidecar(src.sidecar)
    rel = version_dir(src.name, source_sha)
    final = library.root / rel
    map_file, thumb_file = f"{rel}/{src.path.name}", f"{rel}/{THUMBNAIL}"
    if final.is_dir():  # stored before (version folders are never modified): measure the copy
        header, stats, _ = _measure(final / src.path.name)
    else:
        with atomic_folder(final, sync=sync) as tmp:
            (tmp / src.path.name).write_bytes(data)
            header, stats, thumbnail = _measure(tmp / src.path.name, src.path)
            latlong.write_png(tmp / THUMBNAIL, thumbnail)
    stored = {map_file: map_sha, thumb_file: sha256_file(library.root / thumb_file)}
    return EnvEntry(
        env_id=src.name,
        sidecar=sidecar,
        stats=stats,
        source_file=rel_source,
        source_sha256=source_sha,
        data_dir=rel,
        map_file=map_file,
        thumbnail=thumb_file,
        resolution=(header.width, header.height),
        pixel_format=header.pixel_format,
        files=stored,
    )


def _measure(path: Path, named: Path | None = None) -> tuple[latlong.MapHeader, latlong.EnvStats, np.ndarray]:
    """:func:`.measure.measure_file` and the not-black check: ``(header, stats, thumbnail)``.

    ``named``: the source of the copy at ``path`` (a temp name inside the library, a staging
    area on a cluster), which errors name: the same message every run and every worker count."""
    header, stats, thumbnail = measure_file(path, named)
    latlong.check_not_black(stats, named or path)
    return header, stats, thumbnail


def _ingested_message(e: EnvEntry) -> str:
    s = e.stats
    w, h = e.resolution
    return (
        f"{w}x{h} {e.pixel_format} map, mean luminance {s.mean_luminance:.4g}, "
        f"illuminance {s.illuminance_up:.4g}, {s.lighting} "
        f"({s.dominant_share:.0%} of the light in {latlong.CONE_DEG:g}°)"
    )


def ingest_map(store: Library, item: tuple[_Source, str | None], sync: bool = True) -> tuple[Outcome, EnvEntry | None]:
    """One map, start to end (read once, hash, compare with the catalogued source hash given
    in ``item``, store, decode, measure) into a version folder under ``store`` (the library,
    or a cluster run's staging area: :mod:`assetkit.staging`). The same function on the
    ingest's threads (``sync=False``: they flush new folders on a flusher thread) and on
    cluster workers. Returns the map's outcome and, if ingested, its entry; never raises."""
    src, prev_sha = item
    path = str(src.path)
    try:
        sha, map_sha, data = _source_hash(src)
        if prev_sha == sha:
            return Outcome(
                path, "unchanged", kind="environment", asset_id=src.name, message="same content as catalogued"
            ), None
        entry = process_map(store, src, f"{SOURCE_FOLDER}/{src.path.name}", sha, data, map_sha, sync=sync)
        del data
    except Exception as exc:  # any failure reading one map is that map's rejection
        if isinstance(exc, OSError) and is_disk_full(exc):  # the library's disk: stop, commit nothing
            raise library_write_error(exc, store.root) from None
        error, message = rejection(exc)
        kept = "; the catalogued version is kept" if prev_sha is not None else ""
        return Outcome(path, "rejected", asset_id=src.name, error=error, message=message + kept), None
    return Outcome(path, "ingested", kind="environment", asset_id=src.name, message=_ingested_message(entry)), entry


def _ingest_on_threads(
    library: Library, items: list[tuple[_Source, str | None]], workers: int, progress: ProgressSink
) -> list[tuple[Outcome, EnvEntry | None]]:
    """:func:`ingest_map` over ``items`` on ``workers`` threads, results in input order.

    OpenImageIO decodes an EXR on one core and releases the GIL, as do hashing and most numpy
    work, so two maps in flight use both cores. Only the per-map arrays of the maps in flight
    are in memory. New version folders are flushed to disk on a background thread, all of them
    before this returns (and so before the catalog that names them is written)."""
    flushes: list = []
    results: list[tuple[Outcome, EnvEntry | None]] = []

    def handle(item: tuple[_Source, str | None]) -> tuple[Outcome, EnvEntry | None]:
        outcome, entry = ingest_map(library, item, sync=False)
        if entry is not None:  # a folder stored before is flushed again: a cheap no-op
            flushes.append(flusher.submit(fsync_tree, library.root / entry.data_dir))
        return outcome, entry

    with (
        progress.task("environment maps", total=len(items), unit="maps") as task,
        ThreadPoolExecutor(1) as flusher,
        ThreadPoolExecutor(max(1, workers)) as pool,
    ):
        for result in pool.map(handle, items):
            task.advance()
            results.append(result)
        for f in flushes:
            f.result()
    return results


def ingest_roots(library: Library, roots: list[Path], options: IngestOptions, progress: ProgressSink) -> list[Outcome]:
    """Ingest environment folders; the caller holds the library lock. One outcome per map."""
    catalog = read_catalog(library)
    outcomes: list[Outcome] = []
    sources = discover_roots(roots, _discover, outcomes)
    seen: dict[str, str] = {}
    todo: list[_Source] = []
    for src in sources:
        if src.name in seen:
            outcomes.append(
                Outcome(
                    str(src.path),
                    "rejected",
                    asset_id=src.name,
                    error="DuplicateAsset",
                    message=f"same environment id {src.name!r} as {seen[src.name]}",
                )
            )
        else:
            seen[src.name] = str(src.path)
            todo.append(src)

    items = [(src, catalogued_sha(catalog.entries, src.name)) for src in todo]
    if options.client is not None:
        # on the cluster's workers, each new version folder staged (flushed there) and renamed
        # into place by this process in input order (assetkit.staging)
        results = map_assets(
            library, options.client, ingest_map, items, progress=progress, what="environment maps", unit="maps"
        )
    else:
        results = _ingest_on_threads(library, items, options.workers, progress)
    if collect_entries(results, outcomes, catalog.entries, lambda e: e.env_id):
        write_catalog(library, catalog)
    prune_versions(library.root, DATA, {e.data_dir for e in catalog.entries.values()}, depth=1)
    return outcomes
