"""Ingest of pose files into the frame store and ``catalogs/poses.usda``.

Per file: read the bytes once, hash them, skip if the catalog already holds that hash
(unchanged), else recognise and validate (:mod:`.readers`), resample to the target rate
(:mod:`.resample`) and append to a new store segment. After all files the segment is
committed and the catalog rewritten atomically; a file that fails keeps its previous entry.
Files are read and parsed on ``options.workers`` threads (numpy, zlib and hashlib release
the GIL); the writer consumes them in input order, so results are deterministic.
"""

from __future__ import annotations

import io
import os
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path, PurePosixPath

import numpy as np

from ..atomic import atomic_path, remove_stale_temps
from ..budgets import MAX_SOURCE_BYTES, check_frames_budget
from ..errors import AssetkitError, BadArgument, BadFrameRate, LibraryError, UnreadableFile
from ..hashing import sha256_bytes, sha256_file
from ..ingest_types import IngestOptions, Outcome, SourceFile
from ..library import Library
from ..progress import ProgressSink
from ..safe_io import library_write_error, read_regular_bytes
from . import layout as L
from . import paths
from .catalog import (
    PoseCatalog,
    PoseLibraryEntry,
    SequenceEntry,
    collect_betas_garbage,
    read_catalog,
    write_catalog,
)
from .paths import store_dir
from .readers import read_source
from .records import ExpressionLibrary, HandLibrary, Motion, SubjectShape
from .resample import resample_indices, resampled_frames
from .store import FrameStore, SegmentWriter

HAND_CONSTANT_TOL = 1e-6  # radians; float64 peak-to-peak below this = hand pose constant over time
MAX_FILE_BYTES = MAX_SOURCE_BYTES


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


def _read_bytes(path: Path) -> bytes:
    # The read guard every domain uses: regular files only (a FIFO or /dev/zero named like a
    # mocap file is refused, not read), at most MAX_FILE_BYTES.
    return read_regular_bytes(path, MAX_FILE_BYTES, "file", allow_empty=True)


def _work(sf: SourceFile, key: str, known: dict[str, tuple[str, float | None, float | None]], options: IngestOptions):
    """Thread worker: (sha256, record | None if unchanged) or an AssetkitError."""
    try:
        data = _read_bytes(sf.path)
        sha = sha256_bytes(data)
        prev = known.get(key)
        # unchanged: same bytes, same stored rate, and no new --source-fps for a rate that came from the flag
        if (
            prev is not None
            and prev[0] == sha
            and prev[1] in (None, options.fps)
            and (prev[2] is None or options.source_fps in (None, prev[2]))
        ):
            return sha, None
        rec = read_source(sf.path, data, source_fps=options.source_fps)
        if isinstance(rec, Motion) and rec.fps:  # the resample's size, before anything is allocated for it
            frames = resampled_frames(rec.frames, rec.fps, options.fps)
            check_frames_budget(frames, options.max_frames, f"{rec.frames:,} frames at {rec.fps:g} fps", str(sf.path))
        return sha, rec
    except AssetkitError as exc:
        return None, exc
    except MemoryError:
        return None, UnreadableFile("not enough memory to read the file", path=sf.path)
    except Exception as exc:  # last resort: bad input must never end the run with a traceback
        return None, UnreadableFile(f"could not be read ({type(exc).__name__}: {exc})", path=sf.path)


def _ordered_results(files, keys, known, options):
    """Results in input order with at most ``2 * workers`` files in flight (bounded memory)."""
    workers = max(1, int(options.workers))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        pending: deque = deque()
        it = iter(zip(files, keys, strict=True))
        for sf, key in it:
            pending.append((sf, key, pool.submit(_work, sf, key, known, options)))
            if len(pending) >= 2 * workers:
                break
        while pending:
            sf, key, fut = pending.popleft()
            nxt = next(it, None)
            if nxt is not None:
                pending.append((nxt[0], nxt[1], pool.submit(_work, nxt[0], nxt[1], known, options)))
            yield sf, key, fut.result()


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
                        rec = read_source(cand, _read_bytes(cand))
                    except (AssetkitError, OSError):
                        continue
                    if isinstance(rec, SubjectShape):
                        found = rec
                        break
            self.cache[folder] = found
        return self.cache[folder]


def _hand_captured(hand: np.ndarray) -> bool:
    # Subsets without finger capture store a constant pose (often the MANO mean), not zeros:
    # captured means "varies over time". float64 ptp, since float32 noise is ~1e-6.
    return hand.shape[0] > 1 and float(np.ptp(hand, axis=0).max()) > HAND_CONSTANT_TOL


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
    known: dict[str, tuple[str, float | None, float | None]] = {
        k: (e.source_sha256, e.target_fps or e.stored_fps, e.source_fps if e.fps_origin == "flag" else None)
        for k, e in catalog.sequences.items()
    }
    known.update({k: (e.source_sha256, None, None) for k, e in catalog.libraries.items()})
    outcomes: list[Outcome] = []
    writer: SegmentWriter | None = None
    shapes = _ShapeLookup()
    seen: dict[str, str] = {}
    changed = False
    try:
        with (
            progress.task("files", total=len(files), unit="files") as ftask,
            progress.task("source frames", unit="frames") as frtask,
        ):
            results = _ordered_results(files, [k[0] for k in keyed], known, options)
            for (sf, key, (sha, rec)), (_, dataset, subject, name) in zip(results, keyed, strict=True):
                ftask.advance()
                path = str(sf.path)
                if isinstance(rec, AssetkitError):
                    outcomes.append(Outcome(path, "rejected", error=type(rec).__name__, message=rec.message))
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
                if isinstance(rec, Motion):
                    if writer is None:
                        writer = SegmentWriter(store_dir(library), _catalog_segments(catalog))
                    entry = _store_motion(writer, rec, sf, key, dataset, subject, name, sha, options, shapes)
                    catalog.sequences[key] = entry
                    frtask.advance(rec.frames)
                    msg = (
                        f"{rec.kind}: {rec.frames} frames at {rec.fps:g} fps -> {entry.frame_count} at "
                        f"{entry.stored_fps:g} fps; hands {'captured' if entry.hands_captured else 'constant'}"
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
            writer.commit()
        writer = None
        if changed:
            _compact_if_needed(library, catalog, store)
            write_catalog(library, catalog)
    except OSError as exc:  # writing the store or a catalog failed: the library's problem, named as such
        if writer is not None:
            writer.abort()
        raise library_write_error(exc, library.root) from None
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    _gc_libraries(library, catalog)
    collect_betas_garbage(library, catalog)
    store.garbage_collect({e.store.segment for e in catalog.sequences.values()})
    return outcomes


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
    m: Motion,
    sf: SourceFile,
    key: str,
    dataset: str,
    subject: str,
    name: str,
    sha: str,
    options: IngestOptions,
    shapes: _ShapeLookup,
) -> SequenceEntry:
    # A source slower than --fps keeps its own rate: resampling up would store frames twice
    # (24 -> 30 fps repeats every fourth), giving the sequence extra sampling share.
    if m.fps is None:  # readers give every motion a rate (the file's or --source-fps) or reject it
        raise BadFrameRate("motion has no frame rate", path=sf.path)
    fps = float(m.fps)
    stored_fps = min(fps, float(options.fps))
    idx, times = resample_indices(m.frames, fps, stored_fps)
    pose = m.pose[idx]
    rng = writer.add(key, pose, m.jaw[idx], m.trans[idx], idx.astype(np.int32), times)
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
    left = _hand_captured(m.pose[:, L.LEFT_HAND])
    right = _hand_captured(m.pose[:, L.RIGHT_HAND])
    return SequenceEntry(
        sequence_id=key,
        dataset=dataset,
        subject=subject,
        name=name,
        source_file=sf.rel,
        source_sha256=sha,
        source_kind=m.kind,
        surface_model=m.surface_model,
        source_fps=fps,
        fps_origin=m.fps_source,
        stored_fps=stored_fps,
        frame_count=int(idx.size),
        source_frame_count=m.frames,
        duration=float((m.frames - 1) / fps),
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
