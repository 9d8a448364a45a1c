"""Time ``assetkit ingest`` end to end on the paper-scale synthetic AMASS tree.

::

    python bench/bench_ingest.py [OUT_DIR] [--threads 2] [--cold] [--reingest] [--keep]

Builds the source tree once (``bench/paper_library.py``, cached under ``OUT_DIR``, default
``/tmp/akbench``), then runs the real CLI in a child process into a fresh library
``OUT_DIR/bench-ingest-lib`` and prints source frames/s, stored frames/s and the child's peak
RSS (``resource.getrusage(RUSAGE_CHILDREN)``). Targets (issue 2): >= 100,000 source frames/s
and peak RSS < 2 GiB on a 2-core machine. The source files are usually in the page cache
after the build (warm); ``--cold`` first evicts just these files from the page cache
(``posix_fadvise(DONTNEED)``, nobody else's), so the source is read from disk.
``--reingest`` also times a second, no-op ingest (every file hashed, nothing stored).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from paper_library import DEFAULT_OUT, ensure_sources  # noqa: E402

TARGET_SOURCE_FPS = 100_000
TARGET_RSS = 2 << 30
CLI = "from assetkit.cli import main; main()"


def _run(args: list[str]) -> tuple[float, dict]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", CLI, *args], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    try:
        if proc.returncode not in (0, 1):
            raise ValueError
        return wall, json.loads(proc.stdout)
    except ValueError:
        raise SystemExit(f"ingest failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}") from None


def _evict(folder: Path) -> None:
    for path in folder.rglob("*.npz"):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
        finally:
            os.close(fd)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", nargs="?", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--threads", type=int, default=2, help="reader threads (default 2)")
    ap.add_argument("--reingest", action="store_true", help="also time a no-op re-ingest")
    ap.add_argument("--cold", action="store_true", help="evict the source files from the page cache first")
    ap.add_argument("--keep", action="store_true", help="keep the benchmark library afterwards")
    args = ap.parse_args(argv)

    sources, manifest = ensure_sources(args.out_dir, log=lambda m: print(m, file=sys.stderr, flush=True))
    lib = args.out_dir.absolute() / "bench-ingest-lib"
    if lib.exists():
        shutil.rmtree(lib)
    if args.cold:
        _evict(sources)
    wall, report = _run(["ingest", str(sources), "--library", str(lib), "--json", "--threads", str(args.threads)])
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024  # KiB on Linux
    counts = report["counts"]
    stored = sum(o["frames"] for o in report["outcomes"] if o["status"] == "ingested")
    src_frames = manifest["source_frames"]
    store_bytes = sum(p.stat().st_size for p in (lib / "data/poses/store").rglob("*") if p.is_file())
    print(
        f"source tree       {sources}  ({manifest['files']:,} files, {manifest['bytes'] / 2**30:.2f} GiB, "
        f"rates {manifest['files_by_rate']}; built once in {manifest['build_seconds']} s)"
    )
    print(f"ingest            {counts}  threads={args.threads}  (page cache: {'cold' if args.cold else 'warm'})")
    print(f"source frames     {src_frames:,}")
    print(f"stored frames     {stored:,} at 30 fps  (store {store_bytes / 2**30:.2f} GiB)")
    print(f"wall time         {wall:.1f} s  (process start to exit, incl. imports and catalog write)")
    print(f"source frames/s   {src_frames / wall:,.0f}   (target >= {TARGET_SOURCE_FPS:,})")
    print(f"stored frames/s   {stored / wall:,.0f}")
    print(f"peak RSS          {rss / 2**20:,.0f} MiB   (target < {TARGET_RSS / 2**20:,.0f} MiB)")
    ok = src_frames / wall >= TARGET_SOURCE_FPS and rss < TARGET_RSS and counts.get("rejected", 0) == 0
    if args.reingest:
        wall2, report2 = _run(["ingest", str(sources), "--library", str(lib), "--json"])
        print(f"no-op re-ingest   {report2['counts']}  {wall2:.1f} s  ({src_frames / wall2:,.0f} source frames/s)")
    if not args.keep:
        shutil.rmtree(lib)
    print("targets met" if ok else "TARGETS MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
