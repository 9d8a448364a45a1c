"""The environment ingest domain: ``<root>/environments/<name>.<ext>`` (+ ``<name>.json``).

Per map: hash the map and its sidecar (the source hash); a catalogued map with that hash is
unchanged. Otherwise validate the sidecar, decode the map once (header checks first: float
data, RGB, 2:1, size), check every texel (no NaN/Inf/negative), compute the statistics and a
tone-mapped thumbnail, and store the map in a new never-modified version folder (see
:mod:`.paths`). A map with any problem is rejected with its reason and keeps its previously
catalogued version. Maps are processed on ``options.workers`` threads (OpenImageIO and numpy
release the GIL); the catalog is rewritten once at the end (the commit point) and version
folders no entry points to are removed.
"""

from __future__ import annotations

import os
import shutil
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from ..atomic import atomic_dir, prune_versions
from ..hashing import combine_hashes, sha256_file
from ..ingest_types import IngestOptions, Outcome
from ..library import Library
from ..progress import ProgressSink
from ..safe_io import rejection, require_regular
from . import latlong
from .catalog import EnvEntry, read_catalog, write_catalog
from .paths import DATA, SIDECAR_SUFFIX, SOURCE_FOLDER, THUMBNAIL, is_map_file, version_dir
from .sidecar import read_sidecar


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


def _source_hash(src: _Source) -> tuple[str, dict[str, str]]:
    shas = {src.path.name: sha256_file(src.path)}
    if src.sidecar.exists():
        shas[src.sidecar.name] = sha256_file(src.sidecar)
    return combine_hashes(shas.items()), shas


def process_map(library: Library, src: _Source, rel_source: str, source_sha: str) -> EnvEntry:
    """Validate, measure and store one map; raises an :class:`AssetkitError` if rejected."""
    sidecar = read_sidecar(src.sidecar)
    header, rgb = latlong.read_map(src.path)
    latlong.check_texels(rgb, src.path)
    stats = latlong.compute_stats(rgb)
    latlong.check_not_black(stats, src.path)
    rel = version_dir(src.name, source_sha)
    final = library.root / rel
    if not final.is_dir():  # version folders are never modified
        thumb = latlong.tone_map(rgb)
        with atomic_dir(final) as tmp:
            shutil.copyfile(src.path, tmp / src.path.name)
            latlong.write_png(tmp / THUMBNAIL, thumb)
    map_file, thumb_file = f"{rel}/{src.path.name}", f"{rel}/{THUMBNAIL}"
    stored = {f: sha256_file(library.root / f) for f in (map_file, thumb_file)}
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


def _ingested_message(e: EnvEntry) -> str:
    s = e.stats
    w, h = e.resolution
    return (
        f"{w}x{h} {e.pixel_format} map, mean luminance {s.mean_luminance:.4g}, "
        f"illuminance {s.illuminance_up:.4g}, {s.lighting} "
        f"({s.dominant_share:.0%} of the light in {latlong.CONE_DEG:g}°)"
    )


def ingest_roots(library: Library, roots: list[Path], options: IngestOptions, progress: ProgressSink) -> list[Outcome]:
    """Ingest environment folders; the caller holds the library lock. One outcome per map."""
    catalog = read_catalog(library)
    outcomes: list[Outcome] = []
    sources: list[_Source] = []
    for root in roots:
        try:
            sources += _discover(Path(root), outcomes)
        except OSError as exc:
            outcomes.append(
                Outcome(
                    str(root),
                    "rejected",
                    error="UnreadableFile",
                    message=f"folder cannot be listed ({exc.strerror or exc})",
                )
            )
    seen: dict[str, str] = {}
    todo: list[tuple[_Source, str, str, EnvEntry | None]] = []
    for src in sources:
        path = str(src.path)
        if src.name in seen:
            outcomes.append(
                Outcome(
                    path,
                    "rejected",
                    asset_id=src.name,
                    error="DuplicateAsset",
                    message=f"same environment id {src.name!r} as {seen[src.name]}",
                )
            )
            continue
        seen[src.name] = path
        try:
            require_regular(src.path, "environment map")
            sha, _ = _source_hash(src)
        except Exception as exc:
            error, message = rejection(exc)
            outcomes.append(Outcome(path, "rejected", asset_id=src.name, error=error, message=message))
            continue
        prev = catalog.entries.get(src.name)
        if prev is not None and prev.source_sha256 == sha:
            outcomes.append(
                Outcome(path, "unchanged", kind="environment", asset_id=src.name, message="same content as catalogued")
            )
            continue
        todo.append((src, f"{SOURCE_FOLDER}/{src.path.name}", sha, prev))

    def run(item):
        src, rel_source, sha, _ = item
        try:
            return process_map(library, src, rel_source, sha), None
        except Exception as exc:  # any failure reading one map is that map's rejection
            return None, rejection(exc)

    changed = False
    with (
        progress.task("environment maps", total=len(todo), unit="maps") as task,
        ThreadPoolExecutor(max(1, min(options.workers, os.cpu_count() or 1))) as pool,
    ):
        for (src, _, _, prev), (entry, problem) in zip(todo, pool.map(run, todo), strict=True):
            task.advance()
            path = str(src.path)
            if entry is None:
                kept = "; the catalogued version is kept" if prev is not None else ""
                outcomes.append(
                    Outcome(path, "rejected", asset_id=src.name, error=problem[0], message=problem[1] + kept)
                )
                continue
            catalog.entries[src.name] = entry
            changed = True
            outcomes.append(
                Outcome(path, "ingested", kind="environment", asset_id=src.name, message=_ingested_message(entry))
            )
    if changed:
        write_catalog(library, catalog)
    prune_versions(library.root, DATA, {e.data_dir for e in catalog.entries.values()}, depth=1)
    return outcomes
