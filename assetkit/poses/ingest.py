"""Ingest of pose files into the frame store and ``catalogs/poses.usda``: the committer.

Per file: a file whose stat matches the one recorded when its catalogued bytes were read is
unchanged, unread (:mod:`.source_stats`); every other file is read, hashed, recognised,
checked and resampled into float32 by :func:`.prepare.prepare_pose_file` — on
``options.workers`` reader threads (numpy, zlib and hashlib release the GIL), or as Dask tasks
when ``options.client`` is given, the workers writing the stored frames into a staging folder
inside the library. This process alone takes the results in input order (so output does not
depend on timing or on how many readers there are), appends them to a new store segment, and
commits: the segment's columns are fsynced and hashed on two threads while the catalog layer
and its JSON index are exported to temp files (:func:`.catalog.catalog_commit`), the segment is
renamed into place, then the layer replaces the catalog atomically (the commit point). A file that fails keeps
its previous entry; a crash anywhere leaves the previous catalog (temp folders and staged
files are swept by the next ingest).
"""

from __future__ import annotations

import contextlib
import io
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from ..atomic import atomic_path, remove_stale_temps
from ..errors import AssetkitError, BadArgument, LibraryError
from ..file_stat import FileStat, stat_file
from ..hashing import sha256_file
from ..ingest_types import IngestOptions, Outcome, SourceFile
from ..library import Library
from ..ordered import in_order
from ..progress import ProgressSink
from ..safe_io import library_write_error
from ..staging import staging_area
from . import paths
from .catalog import (
    PoseCatalog,
    PoseLibraryEntry,
    SequenceEntry,
    build_catalog_layer,
    catalog_commit,
    collect_betas_garbage,
    read_catalog,
)
from .paths import store_dir
from .prepare import (
    Known,
    Prepared,
    PreparedMotion,
    ReadParams,
    Rejection,
    is_unchanged,
    prepare_pose_file,
    prepare_pose_files,
    read_pose_bytes,
)
from .readers import read_source
from .records import ExpressionLibrary, HandLibrary, SubjectShape
from .source_stats import read_source_stats, unchanged_by_stat, write_source_stats
from .store import FrameStore, SegmentWriter


def source_key(sf: SourceFile, dataset_flag: str | None) -> tuple[str, str, str, str]:
    """``(key, dataset, subject, name)`` of a source file in the AMASS layout
    ``<dataset>/<subject>/<name>_poses.npz`` (the dataset is the first folder under the
    ingested path unless ``--dataset`` names it)."""
    parts = PurePosixPath(sf.rel).parts
    if dataset_flag:
        dataset, inner = dataset_flag, parts
    elif len(parts) >= 2:
        dataset, inner = parts[0], parts[1:]
    else:
        dataset, inner = sf.root.name or "default", parts
    stem = PurePosixPath(inner[-1]).stem
    subject = inner[-2] if len(inner) >= 2 else ""
    return "/".join([dataset, *inner[:-1], stem]), dataset, subject, stem


BATCH_BYTES = 64 << 20  # source bytes per Dask task (about 40 paper-library takes)
BATCH_FILES = 256


class _Done:
    """An already-known result, for files that need no reading (same ``.result()`` as a future)."""

    def __init__(self, value: Prepared):
        self.value = value

    def result(self) -> Prepared:
        return self.value


def _prepared_in_order(
    files: list[SourceFile],
    keys: list[str],
    known: dict[str, Known],
    skip: list[str | None],
    sizes: list[int],
    params: ReadParams,
    options: IngestOptions,
    staging: Path | None,
):
    """``(index, Prepared)`` per file in input order: ``skip[i]`` (the catalogued sha256 of a
    file unchanged by its stat) needs no reading; the others run :func:`prepare_pose_file` on
    reader threads, or on the Dask workers of ``options.client`` (staging their frames), in
    batches of consecutive files (:func:`_batches`)."""
    client = options.client
    if client is None:
        workers = max(1, int(options.workers))
        with ThreadPoolExecutor(max_workers=workers) as pool:

            def submit(i: int) -> Any:
                if skip[i] is not None:
                    return _Done(Prepared(skip[i], None))
                return pool.submit(prepare_pose_file, files[i].path, known.get(keys[i]), params)

            yield from in_order(submit, range(len(files)), 2 * workers)
        return
    assert staging is not None
    slots = max(1, sum(client.nthreads().values()))
    todo = [i for i in range(len(files)) if skip[i] is None]

    def submit_batch(batch: list[int]) -> Any:
        return client.submit(
            prepare_pose_files,
            [files[i].path for i in batch],
            [known.get(keys[i]) for i in batch],
            params,
            [staging / f"{i:06d}.frames" for i in batch],
            pure=False,
        )

    done = 0
    for batch, results in in_order(submit_batch, _batches(todo, sizes, slots), 2 * slots):
        for i, prepared in zip(batch, results, strict=True):
            while done < i:  # files before it that needed no reading
                yield done, Prepared(skip[done], None)
                done += 1
            yield i, prepared
            done = i + 1
    for i in range(done, len(files)):
        yield i, Prepared(skip[i], None)


def _batches(todo: list[int], sizes: list[int], slots: int) -> list[list[int]]:
    """``todo`` in runs of consecutive files, one Dask task each (a task per small file costs
    more in scheduling than in reading): each run closes once it holds a quarter of a worker
    slot's share of the source bytes (about ``4 * slots`` runs, so every worker has several),
    :data:`BATCH_BYTES` or :data:`BATCH_FILES`, whichever comes first."""
    total = sum(sizes[i] for i in todo)
    target = max(1, min(BATCH_BYTES, total // (4 * slots)))
    batches: list[list[int]] = []
    run: list[int] = []
    held = 0
    for i in todo:
        run.append(i)
        held += sizes[i]
        if held >= target or len(run) >= BATCH_FILES:
            batches.append(run)
            run, held = [], 0
    if run:
        batches.append(run)
    return batches


class _ShapeLookup:
    """Subject gender/betas from ``shape.npz`` or ``*_stagei.npz`` beside a sequence."""

    def __init__(self):
        self.cache: dict[Path, SubjectShape | None] = {}

    def __call__(self, folder: Path) -> SubjectShape | None:
        if folder not in self.cache:
            found = None
            candidates = [folder / "shape.npz", *sorted(folder.glob("*_stagei.npz"))]
            for cand in candidates:
                if cand.is_file():
                    try:
                        rec = read_source(cand, read_pose_bytes(cand))
                    except (AssetkitError, OSError):
                        continue
                    if isinstance(rec, SubjectShape):
                        found = rec
                        break
            self.cache[folder] = found
        return self.cache[folder]


def ingest_pose_files(
    library: Library, files: list[SourceFile], options: IngestOptions, progress: ProgressSink
) -> list[Outcome]:
    """Ingest pose-domain files; the caller holds the library lock. Returns one outcome each."""
    if not (np.isfinite(options.fps) and 0 < options.fps <= 1000):
        raise BadArgument(f"--fps must be in (0, 1000], got {options.fps:g}")
    if options.source_fps is not None and not (np.isfinite(options.source_fps) and 0 < options.source_fps <= 1000):
        raise BadArgument(f"--source-fps must be in (0, 1000], got {options.source_fps:g}")
    catalog = read_catalog(library)
    store = FrameStore(store_dir(library))
    store.garbage_collect({e.store.segment for e in catalog.sequences.values()})
    remove_stale_temps(library.path(paths.DATA))  # e.g. a catalog index a killed writer left
    keyed = [source_key(sf, options.dataset) for sf in files]
    keys = [k[0] for k in keyed]
    known: dict[str, Known] = {
        k: (e.source_sha256, e.target_fps or e.stored_fps, e.source_fps if e.fps_origin == "flag" else None)
        for k, e in catalog.sequences.items()
    }
    known.update({k: (e.source_sha256, None, None) for k, e in catalog.libraries.items()})
    params = ReadParams(float(options.fps), options.source_fps, int(options.max_frames))
    recorded = read_source_stats(library)
    stats = [stat_file(sf.path) for sf in files]
    skip: list[str | None] = []
    for key, st in zip(keys, stats, strict=True):
        prev = known.get(key)
        sha = prev[0] if prev is not None else None
        fresh = unchanged_by_stat(recorded.get(key), st, sha) and sha is not None and is_unchanged(sha, prev, params)
        skip.append(sha if fresh else None)
    outcomes: list[Outcome] = []
    writer: SegmentWriter | None = None
    shapes = _ShapeLookup()
    seen: dict[str, str] = {}
    verified: dict[str, tuple[FileStat, str]] = {}  # key -> (stat, sha) read or skipped this run
    changed = False
    stack = contextlib.ExitStack()  # the staging area workers write frames into (with Dask)
    staging = stack.enter_context(staging_area(library)) if options.client is not None else None
    try:
        with (
            progress.task("files", total=len(files), unit="files") as ftask,
            progress.task("source frames", unit="frames") as frtask,
        ):
            sizes = [st.size if st is not None else 0 for st in stats]
            results = _prepared_in_order(files, keys, known, skip, sizes, params, options, staging)
            for i, prepared in results:
                sf, key, (_, dataset, subject, name) = files[i], keys[i], keyed[i]
                sha, rec = prepared.sha256, prepared.record
                ftask.advance()
                path = str(sf.path)
                if isinstance(rec, Rejection):
                    outcomes.append(Outcome(path, "rejected", error=rec.error, message=rec.message))
                    continue
                if key in seen:
                    outcomes.append(
                        Outcome(
                            path,
                            "rejected",
                            error="DuplicateAsset",
                            asset_id=key,
                            message=f"same id {key!r} as {seen[key]}; use --dataset to separate them",
                        )
                    )
                    continue
                seen[key] = path
                assert sha is not None
                if stats[i] is not None and not isinstance(rec, SubjectShape):
                    verified[key] = (stats[i], sha)
                if rec is None:
                    outcomes.append(Outcome(path, "unchanged", asset_id=key, message="same content as catalogued"))
                    continue
                if isinstance(rec, SubjectShape):
                    outcomes.append(
                        Outcome(
                            path,
                            "recognised",
                            kind=rec.kind,
                            message=(
                                f"subject shape file (gender {rec.gender or 'not given'}, {rec.betas.size} betas); "
                                "used for sequences beside it that lack their own"
                            ),
                        )
                    )
                    continue
                if isinstance(rec, PreparedMotion):
                    if writer is None:
                        writer = SegmentWriter(store_dir(library), _catalog_segments(catalog))
                    entry = _store_motion(writer, rec, sf, key, dataset, subject, name, sha, options, shapes)
                    catalog.sequences[key] = entry
                    frtask.advance(rec.source_frame_count)
                    msg = (
                        f"{rec.kind}: {rec.source_frame_count} frames at {rec.source_fps:g} fps -> "
                        f"{entry.frame_count} at {entry.stored_fps:g} fps; "
                        f"hands {'captured' if entry.hands_captured else 'constant'}"
                    )
                    if entry.stored_fps < options.fps:
                        msg += f" (slower than --fps {options.fps:g}: stored at its own rate, each frame once)"
                    outcomes.append(
                        Outcome(path, "ingested", kind=rec.kind, asset_id=key, message=msg, frames=entry.frame_count)
                    )
                else:
                    lib_entry = _store_library(library, rec, sf, key, name, sha)
                    catalog.libraries[key] = lib_entry
                    outcomes.append(
                        Outcome(
                            path,
                            "ingested",
                            kind=lib_entry.source_kind,
                            asset_id=key,
                            message=f"{lib_entry.kind} library, {lib_entry.count} entries",
                        )
                    )
                changed = True
        if writer is not None:
            writer.close_columns()  # fsync and sha256 of the columns on threads ...
        with contextlib.ExitStack() as commit:
            if changed:  # ... while the layer is built and exported to a temp file here
                export = commit.enter_context(catalog_commit(library, catalog))
                export(build_catalog_layer(library, catalog))
            if writer is not None:
                writer.commit()  # the segment first: the catalog must never name a missing one
            writer = None
            if changed and _compact_if_needed(library, catalog, store):
                export(build_catalog_layer(library, catalog))  # the entries moved to the new segment
        # leaving the stack renamed the layer into place: the commit point
    except OSError as exc:  # writing the store or a catalog failed: the library's problem, named as such
        if writer is not None:
            writer.abort()
        raise library_write_error(exc, library.root) from None
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    finally:
        stack.close()  # removes the staging area with anything a failed run left in it
    _record_stats(library, catalog, recorded, verified)
    _gc_libraries(library, catalog)
    collect_betas_garbage(library, catalog)
    store.garbage_collect({e.store.segment for e in catalog.sequences.values()})
    return outcomes


def _record_stats(
    library: Library,
    catalog: PoseCatalog,
    recorded: dict[str, tuple[FileStat, str]],
    verified: dict[str, tuple[FileStat, str]],
) -> None:
    """Keep a stat for every catalogued key whose recorded bytes are the catalog's: this run's
    (read or skipped) first, earlier runs' for keys not ingested now."""
    shas = {k: e.source_sha256 for k, e in catalog.sequences.items()}
    shas.update({k: e.source_sha256 for k, e in catalog.libraries.items()})
    merged = {**recorded, **verified}
    keep = {k: v for k, v in merged.items() if shas.get(k) == v[1]}
    if keep != recorded:
        write_source_stats(library, keep)


def _catalog_segments(catalog: PoseCatalog) -> set[str]:
    return {e.store.segment for e in catalog.sequences.values()}


def _compact_if_needed(library: Library, catalog: PoseCatalog, store: FrameStore) -> int:
    """Rewrite the live sequences into one new segment when dead rows outnumber live ones.

    Replaced sequences leave their old rows in immutable segments ("dead" rows); without this,
    re-ingesting a reprocessed dataset would double the store each time. Returns the rows
    rewritten (0 when not needed). The new segment is written before the catalog that points
    at it, like any ingest, so a kill leaves the previous state.
    """
    seqs = catalog.sorted_sequences()
    live = sum(e.store.count for e in seqs)
    try:
        total = sum(store.segment(name).rows for name in {e.store.segment for e in seqs})
    except LibraryError:
        return 0  # a lost or unreadable segment: QA reports it, and compaction waits for a repair
    if total - live <= live:
        return 0
    writer = SegmentWriter(store_dir(library), _catalog_segments(catalog))
    try:
        for e in seqs:
            cols = {c: store.read_range(e.store, c) for c in ("pose", "jaw", "trans", "source_frame", "time")}
            e.store = writer.add(
                e.sequence_id, cols["pose"], cols["jaw"], cols["trans"], cols["source_frame"], cols["time"]
            )
        writer.commit()
    except BaseException:
        writer.abort()
        raise
    return live


def _store_motion(
    writer: SegmentWriter,
    m: PreparedMotion,
    sf: SourceFile,
    key: str,
    dataset: str,
    subject: str,
    name: str,
    sha: str,
    options: IngestOptions,
    shapes: _ShapeLookup,
) -> SequenceEntry:
    frames = m.stored_frames()
    rng = writer.add(key, frames.pose, frames.jaw, frames.trans, frames.source_frame, frames.time)
    if m.staged is not None:
        os.remove(m.staged)  # appended: the staging folder holds at most a window of files
    gender, gender_origin = m.gender, "file"
    betas = m.betas
    if gender is None or betas.size == 0:
        shape = shapes(sf.path.parent)
        if gender is None and shape is not None and shape.gender is not None:
            gender, gender_origin = shape.gender, "subject-shape"
        if betas.size == 0 and shape is not None:
            betas = shape.betas
    if gender is None:
        gender, gender_origin = "neutral", "default"
    left, right = m.left_hand_captured, m.right_hand_captured
    return SequenceEntry(
        sequence_id=key,
        dataset=dataset,
        subject=subject,
        name=name,
        source_file=sf.rel,
        source_sha256=sha,
        source_kind=m.kind,
        surface_model=m.surface_model,
        source_fps=m.source_fps,
        fps_origin=m.fps_origin,
        stored_fps=m.stored_fps,
        frame_count=m.frame_count,
        source_frame_count=m.source_frame_count,
        duration=float((m.source_frame_count - 1) / m.source_fps),
        gender=gender,
        gender_origin=gender_origin,
        # float32, as the catalog's float[] stores them: the JSON index and the layer agree.
        # All of them: MoSh stores 300 (16 used); the layer keeps 16 and a data file the rest.
        betas=[float(b) for b in np.asarray(betas, dtype=np.float32)],
        hands_captured=left and right,
        left_hand_captured=left,
        right_hand_captured=right,
        store=rng,
        target_fps=float(options.fps),
    )


def _store_library(library: Library, rec, sf: SourceFile, key: str, name: str, sha: str) -> PoseLibraryEntry:
    if isinstance(rec, HandLibrary):
        rel = paths.hand_library(key, sha)
        _save_npy(library.root / rel, rec.poses.astype(np.float32))
        return PoseLibraryEntry(
            key,
            "hands",
            name,
            sf.rel,
            sha,
            rec.kind,
            int(rec.poses.shape[0]),
            rel,
            side=rec.side,
            data_sha256=sha256_file(library.root / rel),
        )
    assert isinstance(rec, ExpressionLibrary)
    rel = paths.expression_library(key, sha)
    arrays = {"weights": rec.weights.astype(np.float32)}
    if rec.eye_pose is not None:
        arrays["eye_pose"] = rec.eye_pose.astype(np.float32)
    if rec.jaw is not None:
        arrays["jaw"] = rec.jaw.astype(np.float32)
    with atomic_path(library.root / rel) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds as allow_pickle
    return PoseLibraryEntry(
        key,
        "expressions",
        name,
        sf.rel,
        sha,
        rec.kind,
        int(rec.weights.shape[0]),
        rel,
        names=rec.names,
        has_eye_pose=rec.eye_pose is not None,
        has_jaw=rec.jaw is not None,
        data_sha256=sha256_file(library.root / rel),
    )


def _save_npy(path: Path, arr: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.getvalue())


def _gc_libraries(library: Library, catalog: PoseCatalog) -> None:
    live = {e.data_path for e in catalog.libraries.values()}
    for sub in (paths.HANDS, paths.EXPRESSIONS):
        folder = library.path(sub)
        if folder.is_dir():
            for f in folder.iterdir():
                rel = f"{sub}/{f.name}"
                if rel not in live:
                    try:
                        os.remove(f)
                    except OSError:
                        pass
