"""Ingest of texture roots into ``data/textures/`` and ``catalogs/textures.usda``.

Per set: hash its files (and the mask it will use); unchanged sets are a no-op; otherwise
check headers, decode the albedo's subsample, compute the skin-tone statistics and copy the
files into ``data/textures/<region>/<name>/<role>-<sha12><ext>`` (content-named, so a new
version never overwrites a file the committed catalog points to). Then the stats table and
finally the catalog are written (the commit point), and files no entry names any more are
removed. A bad set is rejected with its reason and keeps its previous entry, if any.

Files are copied, not hard-linked: image tools rewrite files in place, which would change a
hard-linked library copy behind its recorded sha256.
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import errors as errors_mod
from ..atomic import atomic_path
from ..errors import AssetkitError, BadImage, DuplicateAsset
from ..hashing import combine_hashes, sha256_file
from ..ingest_types import IngestOptions, Outcome
from ..library import Library
from ..progress import ProgressSink
from ..safe_io import library_write_error, rejection, require_regular
from ..schema import TEXTURE_STATS_VERSION
from ..staging import commit_staged, staged_parent, staging_area
from . import imageio, paths
from .catalog import MapRecord, TextureCatalog, TextureEntry, read_catalog, write_catalog
from .checks import SetMeasurement, check_headers, check_map_pixels, measure_set
from .index import remove_unreferenced, write_stats_table
from .layout import MAP_ROLES, REGIONS, TextureSetSource, discover, is_texture_root, read_sidecar
from .mask import mask_from_map


def claims_directory(path: Path) -> bool:
    """A texture root: a folder with ``face/`` or ``body/`` holding ``<id>_<map>`` images."""
    return is_texture_root(Path(path))


def show_path(path: Path | str) -> str:
    """A printable form of a path whose name may not be valid UTF-8."""
    return str(path).encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")


@dataclass
class RegionMask:
    """A library-wide skin mask for one region, (H, W) bool, and where it is stored."""

    mask: np.ndarray
    sha256: str
    file: str  # relative to the library root


def _store_file(library: Library, src: Path, rel: str) -> None:
    dest = library.root / rel
    if dest.is_file():
        return  # content-named: an existing file already holds these bytes
    with atomic_path(dest) as tmp:
        shutil.copyfile(src, tmp)


def _load_region_mask(path: Path) -> np.ndarray:
    _, px = imageio.read_full(path, "mask")
    mask = mask_from_map(imageio.to_unit_float(px))
    if not mask.any():
        raise BadImage("region mask selects no pixels (no value above one half)", path=path)
    return mask


def _region_masks(
    library: Library, catalog: TextureCatalog, options: IngestOptions, outcomes: list[Outcome]
) -> tuple[dict[str, RegionMask], bool]:
    """The region masks to use: newly given ones (stored in the library) or stored ones."""
    masks: dict[str, RegionMask] = {}
    changed = False
    for region, given in (("face", options.face_mask), ("body", options.body_mask)):
        if given is not None:
            given = Path(given)
            try:
                mask = _load_region_mask(given)
                sha = sha256_file(given)
            except AssetkitError as exc:
                outcomes.append(
                    Outcome(
                        show_path(given),
                        "rejected",
                        kind=f"{region}-mask",
                        error=type(exc).__name__,
                        message=f"{region} mask: {exc.message}",
                    )
                )
            else:
                rel = paths.region_mask(region, sha, given.suffix.lower())
                _store_file(library, given, rel)
                if catalog.region_masks.get(region) != (rel, sha):
                    catalog.region_masks[region] = (rel, sha)
                    changed = True
                masks[region] = RegionMask(mask, sha, rel)
                outcomes.append(
                    Outcome(
                        show_path(given),
                        "ingested",
                        kind=f"{region}-mask",
                        message=f"{region} skin mask {mask.shape[1]}x{mask.shape[0]}, {mask.mean():.0%} skin",
                    )
                )
                continue
        if region in catalog.region_masks:
            rel, sha = catalog.region_masks[region]
            try:
                masks[region] = RegionMask(_load_region_mask(library.root / rel), sha, rel)
            except AssetkitError:
                pass  # a stored mask that no longer reads: sets fall back to alpha (QA reports it)
    return masks, changed


def _mask_key(s: TextureSetSource, masks: dict[str, RegionMask]) -> str:
    if "mask" in s.maps:
        return "map"
    if s.region in masks:
        return "region:" + masks[s.region].sha256
    return "alpha"


@dataclass
class _Prepared:
    source: TextureSetSource
    hashes: dict[str, str]
    sidecar: dict
    sidecar_sha: str
    content_sha: str
    measurement: SetMeasurement | None = None
    warnings: list[str] = field(default_factory=list)
    error: AssetkitError | None = None
    error_class: str = ""  # when the failure was not an AssetkitError: its class name
    unchanged: bool = False
    staged: set[str] = field(default_factory=set)  # stored paths copied into a staging area
    stage_error: OSError | None = None  # copying into the staging area failed (the library's disk)


def _prepare(s: TextureSetSource, masks: dict[str, RegionMask], known: dict[str, str]) -> _Prepared:
    """Thread worker: hashes, sidecar, and (unless unchanged) header checks and statistics."""
    prep = _Prepared(s, {}, {}, "", "")
    try:
        if s.errors:
            raise s.errors[0]
        for role, path in s.maps.items():
            require_regular(path, f"{role} map")  # a FIFO or device named like a map: refused, not opened
            try:
                prep.hashes[role] = sha256_file(path)
            except OSError as exc:
                from ..errors import UnreadableFile

                raise UnreadableFile(f"{role} map cannot be read ({exc.strerror or exc})", path=path) from None
        if s.sidecar is not None:
            prep.sidecar = read_sidecar(s.sidecar)
            prep.sidecar_sha = sha256_file(s.sidecar)
        parts = [(f"map:{r}", h) for r, h in prep.hashes.items()]
        parts += [
            ("sidecar", prep.sidecar_sha or "none"),
            ("mask", _mask_key(s, masks)),
            ("stats", str(TEXTURE_STATS_VERSION)),
        ]
        prep.content_sha = combine_hashes(parts)
        if known.get(s.texture_id) == prep.content_sha:
            prep.unchanged = True
            return prep
        infos, findings = check_headers(s.maps, s.texture_id)
        errors = [f for f in findings if f.severity == "error"]
        prep.warnings = [f.message for f in findings if f.severity == "warning"]
        if errors:
            more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
            cls = getattr(errors_mod, errors[0].check, BadImage)  # keep the finding's error class
            raise cls(errors[0].message + more, path=errors[0].file or None)
        for role in sorted(s.maps):
            if role != "albedo":  # the albedo is decoded whole below; data maps were only header-read
                check_map_pixels(s.maps[role], role)
        region_mask = masks[s.region].mask if ("mask" not in s.maps and s.region in masks) else None
        prep.measurement = measure_set(s.maps, infos, region_mask)
    except AssetkitError as exc:
        prep.error = exc
    except Exception as exc:  # any failure reading one set is that set's rejection (class kept)
        prep.error_class, message = rejection(exc)
        prep.error = BadImage(message, path=s.maps.get("albedo"))
    return prep


def _stored_rel(s: TextureSetSource, role: str, sha: str) -> str:
    """Where a map is stored, relative to the library root (content-named)."""
    return paths.stored_map(s.region, s.name, role, sha, s.maps[role].suffix.lower())


def _prepare_shared(s: TextureSetSource, shared: tuple[dict[str, RegionMask], dict[str, str], Path, Path]) -> _Prepared:
    """Cluster task: :func:`_prepare` with the region masks and known hashes scattered once,
    then the set's maps copied (and flushed) into the staging area ``shared[3]`` under their
    library paths, unless the library ``shared[2]`` holds them already; the committer renames
    them into place (:mod:`assetkit.staging`), so copying is not its serial work."""
    masks, known, library_root, staging = shared
    prep = _prepare(s, masks, known)
    if prep.error is None and not prep.unchanged:
        try:
            for role in sorted(s.maps):
                rel = _stored_rel(s, role, prep.hashes[role])
                if not (library_root / rel).is_file():
                    staged_parent(staging, rel)  # refuses to recreate a removed staging area
                    _store_file(Library(staging), s.maps[role], rel)
                    prep.staged.add(rel)
        except OSError as exc:
            prep.stage_error = exc
    return prep


def _entry(library: Library, prep: _Prepared, staging: Path | None = None) -> TextureEntry:
    """The set's catalog entry, its maps stored: copied now, or (``staging``: a cluster run)
    renamed from the staging area where the worker copied them."""
    s, m = prep.source, prep.measurement
    if prep.stage_error is not None:
        raise prep.stage_error
    if m is None:  # only measured sets reach the catalog
        raise ValueError(f"texture set {s.name} was not measured")
    maps: dict[str, MapRecord] = {}
    for role in MAP_ROLES:
        if role not in s.maps:
            continue
        src = s.maps[role]
        sha = prep.hashes[role]
        rel = _stored_rel(s, role, sha)
        if staging is not None and rel in prep.staged:
            commit_staged(staging, library, rel)
        else:
            _store_file(library, src, rel)
        info = m.infos[role]
        maps[role] = MapRecord(
            rel, sha, s.rel(src), info.width, info.height, info.channels, info.pixel_format, info.colour_space
        )
    return TextureEntry(
        texture_id=s.texture_id,
        region=s.region,
        name=s.name,
        gender=prep.sidecar.get("gender") or "unknown",
        source=prep.sidecar.get("source", ""),
        licence=prep.sidecar.get("licence", ""),
        content_sha256=prep.content_sha,
        maps=maps,
        mask_source=m.mask_source,
        stats=m.stats,
        stats_step=m.step,
        sidecar_file=s.rel(s.sidecar) if s.sidecar else "",
        sidecar_sha256=prep.sidecar_sha,
        warnings=prep.warnings,
    )


def _replaced_note(previous: TextureEntry | None, entry: TextureEntry) -> str:
    """Say so when a new version replaces a catalogued set (never silently): ids are the
    region and name only, so a set from another root with the same name takes its place."""
    if previous is None:
        return ""
    old = previous.maps.get("albedo")
    was = f" (was {old.source_file}, sha256 {old.sha256.split(':')[-1][:12]})" if old else ""
    return f"; replaces the catalogued version{was}"


def ingest_roots(library: Library, roots: list[Path], options: IngestOptions, progress: ProgressSink) -> list[Outcome]:
    """Ingest texture roots; the caller holds the library lock. One outcome per set."""
    catalog = read_catalog(library)
    outcomes: list[Outcome] = []
    masks, changed = _region_masks(library, catalog, options, outcomes)
    sets: list[TextureSetSource] = []
    for root in roots:
        found = discover(Path(root))
        sets.extend(found.sets)
        outcomes.extend(Outcome(show_path(p), "ignored", message=msg) for p, msg in found.ignored)
    claimants: dict[str, list[TextureSetSource]] = {}
    for s in sets:
        claimants.setdefault(s.texture_id, []).append(s)
    for tid, group in claimants.items():
        if len(group) > 1:
            roots_txt = ", ".join(show_path(g.root) for g in group)
            for g in group:
                g.errors.insert(
                    0, DuplicateAsset(f"texture id {tid!r} is given by {len(group)} roots ({roots_txt})", asset_id=tid)
                )
    known = {tid: e.content_sha256 for tid, e in catalog.entries.items()}
    with (
        progress.task("texture sets", total=len(sets), unit="sets") as task,
        ThreadPoolExecutor(max_workers=max(1, int(options.workers))) as pool,
        contextlib.ExitStack() as stack,
    ):
        staging: Path | None = None
        if options.client is not None:
            # decoding, statistics and copying on the cluster's workers; the region masks travel
            # once per worker (scattered), each set's result (hashes, headers, statistics) comes
            # back small, its maps wait in the staging area
            staging = stack.enter_context(staging_area(library))
            [shared] = options.client.scatter([(masks, known, library.root, staging)], broadcast=True)
            futures = options.client.map(_prepare_shared, sets, shared=shared, pure=False)
            # on an early exit (a full library disk) tasks not yet run must not start copying
            # into a staging area about to be removed: cancel them before it is (LIFO exit)
            stack.callback(options.client.cancel, futures)
            prepared: Iterator[_Prepared] = (
                f.result() for f in futures
            )  # in input order: the catalog does not depend on timing
        else:
            prepared = pool.map(lambda s: _prepare(s, masks, known), sets)
        for prep in prepared:
            task.advance()
            s = prep.source
            where = show_path(s.maps.get("albedo") or (s.files() or [s.root / s.region])[0])
            if prep.error is not None:
                msg = prep.error.message
                if prep.error.path and show_path(prep.error.path) != where:
                    msg = f"{show_path(Path(prep.error.path).name)}: {msg}"
                if s.texture_id in catalog.entries:
                    msg += " (the previously ingested version is kept)"
                outcomes.append(
                    Outcome(
                        where,
                        "rejected",
                        kind=f"{s.region}-texture",
                        asset_id=show_path(s.texture_id),
                        error=prep.error_class or type(prep.error).__name__,
                        message=msg,
                    )
                )
                continue
            if prep.unchanged:
                outcomes.append(
                    Outcome(
                        where,
                        "unchanged",
                        kind=f"{s.region}-texture",
                        asset_id=s.texture_id,
                        message="same content as catalogued",
                    )
                )
                continue
            previous = catalog.entries.get(s.texture_id)
            try:
                entry = _entry(library, prep, staging)
            except OSError as exc:  # copying into the library failed: the library's problem, not the set's
                raise library_write_error(exc, library.root) from None
            catalog.entries[s.texture_id] = entry
            changed = True
            st, a = entry.stats, entry.maps["albedo"]
            outcomes.append(
                Outcome(
                    where,
                    "ingested",
                    kind=f"{s.region}-texture",
                    asset_id=s.texture_id,
                    message=(
                        f"{a.width}x{a.height} {a.pixel_format} {a.colour_space}; "
                        f"Monk {st.monk}, ITA {st.ita_deg:.1f} deg, "
                        f"sRGB mean {tuple(round(v) for v in st.srgb8_mean)}; mask from {entry.mask_source}"
                        + "".join(f"; warning: {w}" for w in entry.warnings)
                        + _replaced_note(previous, entry)
                    ),
                )
            )
    if changed:
        write_stats_table(library, catalog)
        write_catalog(library, catalog)  # the commit point
        remove_unreferenced(library, catalog)
    return outcomes


__all__ = ["claims_directory", "ingest_roots", "REGIONS"]
