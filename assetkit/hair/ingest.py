"""The hair ingest domain: ``<root>/hair/<kind>/<name>/`` folders holding ``hair.usd[a|c]``
and ``asset.json``.

Per asset: hash every file of the folder; a catalogued asset with that hash is unchanged.
Otherwise validate the sidecar (:mod:`.sidecar`) and the curves (:mod:`.curves`); a rejected
asset keeps its catalogued version. Accepted files are copied into a new never-modified version
folder with the canonical ``payload.usdc``, the catalog is rewritten once (the commit point)
and version folders no entry points to are removed.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from ..atomic import atomic_folder, prune_versions
from ..errors import BadCurves, BadSidecar
from ..hashing import combine_hashes, sha256_file
from ..ingest_types import IngestOptions, Outcome
from ..library import Library
from ..progress import ProgressSink
from ..safe_io import is_disk_full, library_write_error, rejection
from ..staging import catalogued_sha, collect_entries, discover_roots, map_assets
from .catalog import HairEntry, read_catalog, write_catalog
from .curves import read_curves, write_payload
from .paths import CURVES_NAMES, DATA, KINDS, PAYLOAD, SIDECAR_NAME, SOURCE_FOLDER, version_dir
from .sidecar import read_sidecar


def claims_directory(path: str | Path) -> bool:
    """A hair root is a folder named ``hair`` holding ``<kind>/<name>/asset.json`` folders."""
    path = Path(path)
    if path.name != SOURCE_FOLDER:
        return False
    try:
        return any((path / k).is_dir() for k in KINDS) or any(path.glob(f"*/*/{SIDECAR_NAME}"))
    except OSError:
        return False


def _asset_files(folder: Path) -> list[str]:
    out = []
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        out += [(Path(dirpath) / f).relative_to(folder).as_posix() for f in filenames if not f.startswith(".")]
    return sorted(out)


def _discover(root: Path, outcomes: list[Outcome]) -> list[tuple[Path, str, str]]:
    found = []
    for kind_dir in sorted(p for p in root.iterdir() if not p.name.startswith(".")):
        if not kind_dir.is_dir():
            outcomes.append(
                Outcome(str(kind_dir), "ignored", message="a file at the top of hair/; assets sit in <kind>/<name>/")
            )
            continue
        if kind_dir.name not in KINDS:
            outcomes.append(
                Outcome(
                    str(kind_dir),
                    "rejected",
                    error="BadSidecar",
                    message=f"unknown hair kind folder; expected one of {', '.join(KINDS)}",
                )
            )
            continue
        for asset_dir in sorted(p for p in kind_dir.iterdir() if not p.name.startswith(".")):
            if asset_dir.is_dir():
                found.append((asset_dir, kind_dir.name, asset_dir.name))
            else:
                outcomes.append(Outcome(str(asset_dir), "ignored", message="not inside a <kind>/<name>/ asset folder"))
    return found


def process_asset(library: Library, folder: Path, kind: str, name: str, files: list[str], source_sha: str) -> HairEntry:
    """Validate, check and store one asset folder; raises an :class:`AssetkitError` if rejected."""
    sidecar = read_sidecar(folder / SIDECAR_NAME, kind, name)
    curve_files = [f for f in files if f in CURVES_NAMES]
    if len(curve_files) != 1:
        what = "no" if not curve_files else f"{len(curve_files)}"
        raise BadCurves(
            f"{what} curves file ({' / '.join(CURVES_NAMES)}) in the asset folder; exactly one is needed", path=folder
        )
    hair = read_curves(folder / curve_files[0])
    rel = version_dir(f"{kind}/{name}", source_sha)
    final = library.root / rel
    if not final.is_dir():  # same content stored before: version folders are never modified
        with atomic_folder(final) as tmp:
            for f in files:
                (tmp / "files" / f).parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(folder / f, tmp / "files" / f)
            write_payload(hair, tmp / PAYLOAD)
    lo, hi = hair.extent()
    stored = [f"{rel}/files/{f}" for f in files] + [f"{rel}/{PAYLOAD}"]
    return HairEntry(
        asset_id=f"{kind}/{name}",
        sidecar=sidecar,
        source_sha256=source_sha,
        data_dir=rel,
        payload=f"{rel}/{PAYLOAD}",
        stats={
            "curves": hair.curves,
            "points": hair.points,
            "mean_length_m": hair.mean_length(),
            "extent_min": lo.tolist(),
            "extent_max": hi.tolist(),
        },
        files={f: sha256_file(library.root / f) for f in stored},
    )


def ingest_asset(store: Library, item: tuple[Path, str, str, str | None]) -> tuple[Outcome, HairEntry | None]:
    """One asset folder, start to end: hash, compare with the catalogued source hash
    (``item``: folder, kind, name, that hash or None), check, store its version folder under
    ``store`` (the library, or a cluster run's staging area: :mod:`assetkit.staging`).
    Returns its outcome and, if ingested, its entry; never raises for a bad asset."""
    folder, kind, name, prev_sha = item
    asset_id, path = f"{kind}/{name}", str(folder)
    try:
        files = _asset_files(folder)
        if SIDECAR_NAME not in files:
            raise BadSidecar(f"no {SIDECAR_NAME} in the asset folder", path=folder)
        sha = combine_hashes((f, sha256_file(folder / f)) for f in files)
        if prev_sha == sha:
            return Outcome(path, "unchanged", kind=kind, asset_id=asset_id, message="same content as catalogued"), None
        entry = process_asset(store, folder, kind, name, files, sha)
    except Exception as exc:  # any failure reading one asset is that asset's rejection
        if isinstance(exc, OSError) and is_disk_full(exc):  # the library's disk: stop, commit nothing
            raise library_write_error(exc, store.root) from None
        error, message = rejection(exc)
        kept = "; the catalogued version is kept" if prev_sha is not None else ""
        return Outcome(path, "rejected", asset_id=asset_id, error=error, message=message + kept), None
    s = entry.stats
    message = f"{kind} hair, {s['curves']} curves, {s['points']} points, mean strand {s['mean_length_m'] * 100:.1f} cm"
    return Outcome(path, "ingested", kind=kind, asset_id=asset_id, message=message), entry


def ingest_roots(library: Library, roots: list[Path], options: IngestOptions, progress: ProgressSink) -> list[Outcome]:
    """Ingest hair roots; the caller holds the library lock. One outcome per asset."""
    catalog = read_catalog(library)
    outcomes: list[Outcome] = []
    assets = discover_roots(roots, _discover, outcomes)
    items = [(folder, kind, name, catalogued_sha(catalog.entries, f"{kind}/{name}")) for folder, kind, name in assets]
    results = map_assets(
        library, options.client, ingest_asset, items, progress=progress, what="hair assets", unit="assets"
    )
    if collect_entries(results, outcomes, catalog.entries, lambda e: e.asset_id):
        write_catalog(library, catalog)
    prune_versions(library.root, DATA, {e.data_dir for e in catalog.entries.values()}, depth=2)
    return outcomes
