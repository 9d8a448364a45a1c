"""Benchmark of ``assetkit sample`` (render recipes) on the paper-scale pose library.

::

    python bench/bench_recipes.py [OUT_DIR] [--big N]     # default /tmp/akbench; --big 10000000

Library: a hard-linked copy of the 2,000,000-frame paper library (bench/paper_library.py)
plus the embedded default library's hand/expression, texture and clothing sources and its
identity fits. Each figure is one ``assetkit`` process (interpreter start included) with its
peak RSS: ``sample --n 100000`` (1 and 5 frames per identity), and ``sample --n BIG --shards 8``
for bounded memory. Target (issue 7): 100,000 rows within 10 s.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from bench_sample_poses import same_stamp, sampling_library  # noqa: E402
from paper_library import DEFAULT_OUT  # noqa: E402
from timing import ASSETKIT, timed  # noqa: E402


def recipe_library(out_dir: Path) -> Path:
    from assetkit.default_library import DEFAULT_SEED, clothing, identity, textures
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library

    base = sampling_library(out_dir)
    dest = out_dir / "recipe-library"
    stamp = base / "built-from.json"  # the paper library it comes from: rebuilt when that changed
    if (dest / "data" / "identity").is_dir() and same_stamp(stamp, dest):
        return dest
    if dest.exists():
        shutil.rmtree(dest)
    subprocess.run(["cp", "-al", str(base), str(dest)], check=True)
    src = out_dir / "recipe-extra"
    if src.exists():
        shutil.rmtree(src)
    src.mkdir(parents=True)
    roots = []
    for part in (identity, textures, clothing):
        roots += part.make_sources(src, DEFAULT_SEED)
    lib = Library(dest)
    report = ingest(lib, roots, IngestOptions())
    assert report.ok, report.rejected
    identity.after_ingest(lib, src, DEFAULT_SEED)
    return dest  # its built-from.json is the base's (hard-linked by the copy)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("out_dir", nargs="?", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--big", type=int, default=10_000_000, help="rows of the bounded-memory run (0: skip)")
    args = ap.parse_args()
    lib = recipe_library(args.out_dir)
    out = args.out_dir / "recipes-out"
    print(f"library {lib}")
    # Warm-up: pose classes are fitted once for this library (not part of the sampling figure).
    subprocess.run(
        [*ASSETKIT, "classify-poses", "--library", str(lib)],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    for f in (1, 5):
        for rep in range(2):
            wall, rss = timed(
                [
                    *ASSETKIT,
                    "sample",
                    "--library",
                    str(lib),
                    "--n",
                    "100000",
                    "--frames-per-identity",
                    str(f),
                    "--out",
                    str(out),
                ]
            )
            print(
                f"sample --n 100000 --frames-per-identity {f}   {wall:6.2f} s  peak RSS {rss:6.0f} MiB "
                f"(run {rep + 1}; target <= 10 s)"
            )
    if args.big:
        wall, rss = timed(
            [
                *ASSETKIT,
                "sample",
                "--library",
                str(lib),
                "--n",
                str(args.big),
                "--shards",
                "8",
                "--frames-per-identity",
                "5",
                "--out",
                str(out),
            ]
        )
        print(f"sample --n {args.big:,} --shards 8         {wall:6.1f} s  peak RSS {rss:6.0f} MiB")
    shutil.rmtree(out, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
