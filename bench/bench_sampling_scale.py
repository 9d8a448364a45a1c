"""How ``sample-poses`` scales: libraries of 0.5, 1, 2 and 4 M frames x 10k, 100k and 1M rows.

::

    python bench/bench_sampling_scale.py [ROOT] [--frames 500000,1000000,2000000,4000000]
                                          [--n 10000,100000,1000000] [--drop-sources]

``ROOT`` (default ``/tmp/akscale``) gets one folder per library size, ``ROOT/f<frames>`` (the
paper library of that size, built once, plus the MANO and expression sources of
``bench_sample_poses.sampling_library``); 4 M frames cost about 12 GiB of sources and a few
minutes to build. ``--drop-sources`` deletes each size's generated source files once its library
is ingested (the manifest stays, so the folder is reused; the library is all sampling reads).

Every figure is one fresh ``assetkit sample-poses`` process (``timing.timed``: wall seconds
including interpreter start, peak RSS of the process tree), after an untimed warm-up run per
library (pose classes fitted, page cache warm). Printed: the table of time / peak memory with
the 1-min load average beside each figure, the time per extra row (slope between the largest
two ``n``) and the memory per extra million library frames at each ``n`` (slope between the
smallest and largest library), against issue 19's targets: cost linear in ``n``, memory flat in
the library's size (a few bytes a frame), ``--n 1000000`` on 4 M frames <= 700 MiB.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from bench_sample_poses import sampling_library  # noqa: E402
from timing import ASSETKIT, timed  # noqa: E402


def _ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", nargs="?", type=Path, default=Path("/tmp/akscale"))
    ap.add_argument("--frames", type=_ints, default=[500_000, 1_000_000, 2_000_000, 4_000_000])
    ap.add_argument("--n", type=_ints, default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--drop-sources", action="store_true", help="delete generated sources once ingested")
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "2")
    print(f"1-min load average at start {os.getloadavg()[0]:.2f}", flush=True)
    libs = {}
    for frames in args.frames:
        folder = args.root / f"f{frames}"
        libs[frames] = lib = sampling_library(folder, frames=frames)
        if args.drop_sources:
            shutil.rmtree(folder / "sources" / "amass", ignore_errors=True)
            shutil.rmtree(folder / "sampling-extra", ignore_errors=True)
        timed([*ASSETKIT, "classify-poses", "--library", str(lib)])
        timed([*ASSETKIT, "sample-poses", "--library", str(lib), "--n", "1000", "--out", str(folder / "warm.parquet")])
        print(f"library of {frames:,} frames ready: {lib}", flush=True)
    results: dict[tuple[int, int], tuple[float, float, float]] = {}
    for frames, lib in libs.items():
        out = args.root / f"f{frames}" / "scale.parquet"
        for n in args.n:
            load = os.getloadavg()[0]
            wall, rss = timed([*ASSETKIT, "sample-poses", "--library", str(lib), "--n", str(n), "--out", str(out)])
            results[frames, n] = (wall, rss, load)
            print(f"  {frames:>9,} frames  --n {n:>9,}  {wall:7.2f} s  {rss:6.0f} MiB  (load {load:.1f})", flush=True)
        out.unlink(missing_ok=True)
    print()
    print("| library frames | " + " | ".join(f"--n {n:,}" for n in args.n) + " |")
    print("| --- | " + " | ".join("---" for _ in args.n) + " |")
    for frames in args.frames:
        cells = [
            f"{results[frames, n][0]:.2f} s / {results[frames, n][1]:.0f} MiB (load {results[frames, n][2]:.1f})"
            for n in args.n
        ]
        print(f"| {frames:,} | " + " | ".join(cells) + " |")
    print()
    if len(args.n) >= 2:
        n0, n1 = args.n[-2], args.n[-1]
        for frames in args.frames:
            slope = (results[frames, n1][0] - results[frames, n0][0]) / (n1 - n0) * 1e6
            print(f"time per extra million rows, {frames:,} frames ({n0:,} -> {n1:,}): {slope:.2f} s")
    if len(args.frames) >= 2:
        f0, f1 = args.frames[0], args.frames[-1]
        for n in args.n:
            per_m = (results[f1, n][1] - results[f0, n][1]) / ((f1 - f0) / 1e6)
            print(
                f"peak memory per extra million library frames at --n {n:,}: {per_m:+.1f} MiB "
                f"({per_m * 2**20 / 1e6:+.1f} bytes a frame; target: a few bytes a frame)"
            )
    if (4_000_000, 1_000_000) in results:
        rss = results[4_000_000, 1_000_000][1]
        print(f"--n 1,000,000 on 4,000,000 frames: {rss:.0f} MiB peak (target <= 700 MiB)")
    print(f"1-min load average at end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
