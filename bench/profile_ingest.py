"""Where ``assetkit ingest`` of the paper library spends its time: a per-thread timeline.

::

    python bench/profile_ingest.py [OUT_DIR] [--threads 2] [--buckets 20]

Runs the ingest in this process (into a fresh ``OUT_DIR/profile-ingest-lib``, sources from
``bench/paper_library.py``) with the stages of the pipeline wrapped to record spans
(``time.perf_counter`` and ``time.thread_time`` at entry and exit, per thread). Prints, per
thread, the wall and CPU seconds of each stage (outermost spans only, so nothing is counted
twice), and a timeline: for each slice of the run, what each thread was doing. The committer
thread's "waiting" is the time it spent blocked on the next file's result. The wrapping costs
a few microseconds a call (a few thousand calls), so the figures are the ingest's own.
"""

from __future__ import annotations

import argparse
import functools
import os
import shutil
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from paper_library import DEFAULT_OUT, ensure_sources  # noqa: E402

SPANS: list[tuple[str, str, float, float, float]] = []  # (thread, stage, t0, t1, cpu seconds)
_DEPTH = threading.local()


def _wrap(owner, name: str, stage: str) -> None:
    fn = getattr(owner, name)

    @functools.wraps(fn)
    def timed(*args, **kwargs):
        depth = getattr(_DEPTH, "d", 0)
        _DEPTH.d = depth + 1
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            return fn(*args, **kwargs)
        finally:
            _DEPTH.d = depth
            if depth == 0:  # outermost only: inner stages are reported by their own runs below
                SPANS.append((threading.current_thread().name, stage, t0, time.perf_counter(), time.thread_time() - c0))

    setattr(owner, name, timed)


def _wrap_inner(owner, name: str, stage: str, inner: dict) -> None:
    """Count ``stage`` inside whatever outer span runs it (per-thread CPU and wall totals)."""
    fn = getattr(owner, name)

    @functools.wraps(fn)
    def timed(*args, **kwargs):
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            return fn(*args, **kwargs)
        finally:
            key = (threading.current_thread().name, stage)
            w, c, n = inner.get(key, (0.0, 0.0, 0))
            inner[key] = (w + time.perf_counter() - t0, c + time.thread_time() - c0, n + 1)

    setattr(owner, name, timed)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", nargs="?", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--buckets", type=int, default=20)
    args = ap.parse_args(argv)
    sources, manifest = ensure_sources(args.out_dir, log=lambda m: print(m, file=sys.stderr, flush=True))
    lib_dir = args.out_dir.absolute() / "profile-ingest-lib"
    if lib_dir.exists():
        shutil.rmtree(lib_dir)

    t_start = time.perf_counter()
    c_start = time.process_time()
    l0 = os.getloadavg()[0]
    from assetkit import ingest as top
    from assetkit import ordered, usd
    from assetkit.ingest_types import IngestOptions
    from assetkit.library import Library
    from assetkit.poses import catalog, prepare, readers, records, store
    from assetkit.poses import ingest as pi

    t_imported = time.perf_counter()
    inner: dict = {}
    # (module or class, function, stage name, counted inside an outer span?)
    stages = [
        # reader threads
        (pi, "prepare_pose_file", "prepare file", False),
        (prepare, "read_pose_bytes", "read bytes", True),
        (prepare, "digest_source", "sha256 + member CRCs", True),
        (prepare, "read_source", "read_source (parse+check)", True),
        (readers._Members, "__init__", "  zip directory (np.load)", True),
        (readers._Members, "_stored_view", "  member view + CRC", True),
        (readers, "_check_motion", "  value checks", True),
        (prepare, "_prepare_motion", "resample + float32", True),
        (records.Motion, "pose_rows", "  pose_rows", True),
        # committer
        (top, "collect_sources", "collect sources", False),
        (top, "ensure_layout", "ensure layout", False),
        (pi, "read_catalog", "read catalog", False),
        (pi, "read_source_stats", "read stats", False),
        (pi, "stat_file", "stat sources", False),
        (pi, "_store_motion", "append to segment", False),
        (store._ColumnAppender, "append", "  column writes", True),
        (pi, "build_catalog_layer", "build catalog layer", False),
        (usd, "export_layer", "export catalog layer", False),
        (catalog, "_write_cache", "write JSON index", False),
        (pi, "_record_stats", "record stats", False),
        (pi, "collect_betas_garbage", "betas gc", False),
        (store.SegmentWriter, "commit", "segment commit (join hash)", False),
        # the segment's own threads
        (store.SegmentWriter, "_sync", "fsync columns", False),
        (store.SegmentWriter, "_hash", "sha256 columns", False),
    ]
    for owner, name, stage, nested in stages:
        if nested:
            _wrap_inner(owner, name, stage, inner)
        else:
            _wrap(owner, name, stage)

    # the committer's wait for each result
    real_in_order = ordered.in_order

    def in_order_timed(submit, items, window):
        it = real_in_order(submit, items, window)
        while True:
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                item = next(it)
            except StopIteration:
                return
            SPANS.append(
                (
                    threading.current_thread().name,
                    "waiting for results",
                    t0,
                    time.perf_counter(),
                    time.thread_time() - c0,
                )
            )
            yield item

    pi.in_order = in_order_timed  # type: ignore[assignment]

    lib = Library(lib_dir)
    report = top.ingest(lib, [sources], IngestOptions(workers=args.threads))
    t_end = time.perf_counter()
    cpu = time.process_time() - c_start
    print(
        f"ingest in-process: {t_end - t_start:.2f} s wall ({t_imported - t_start:.2f} s imports), CPU {cpu:.2f} s; "
        f"{len(report.outcomes)} outcomes; load {l0:.1f} -> {os.getloadavg()[0]:.1f}"
    )
    totals: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(lambda: [0.0, 0.0, 0]))
    for thread, stage, t0, t1, c in SPANS:
        row = totals[thread][stage]
        row[0] += t1 - t0
        row[1] += c
        row[2] += 1
    for (thread, stage), (w, c, n) in inner.items():
        row = totals[thread][stage]
        row[0] += w
        row[1] += c
        row[2] += n
    for thread in sorted(totals):
        print(f"\n[{thread}]")
        for stage, (w, c, n) in sorted(totals[thread].items(), key=lambda kv: -kv[1][0]):
            print(f"  {stage:32s} wall {w:7.2f} s  CPU {c:7.2f} s  calls {int(n)}")
    # timeline: per slice of the run, the stage taking most of each thread's time, and how busy
    t_first = t_imported
    width = (t_end - t_first) / args.buckets
    threads = sorted({s[0] for s in SPANS})
    print(f"\ntimeline from imports done, {width:.2f} s a slice: main stage (share of the slice in spans)")
    print("  t (s)  " + "".join(f"{t[:30]:32s}" for t in threads))
    for b in range(args.buckets):
        lo, hi = t_first + b * width, t_first + (b + 1) * width
        cells = []
        for thread in threads:
            share: dict[str, float] = defaultdict(float)
            for th, stage, t0, t1, _ in SPANS:
                if th == thread and t1 > lo and t0 < hi:
                    share[stage] += min(t1, hi) - max(t0, lo)
            busy = sum(share.values())
            main_stage = max(share, key=lambda k: share[k]) if share else "."
            cells.append(f"{main_stage[:24]:24s} {busy / width:4.0%}   ")
        print(f"{lo - t_first:6.2f}  " + "".join(cells))
    shutil.rmtree(lib_dir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
