"""Benchmark of the environment, camera and hair columns of ``assetkit sample``.

::

    python bench/bench_scene.py [--n 100000] [--repeats 3]

On the embedded default library (built on first use in ``$ASSETKIT_CACHE``), in one process:
``write_recipes`` of ``--n`` rows (5 frames per identity, one shard) with the scene columns and
without them (``--no-scene``), alternating, ``--repeats`` times each; the fastest of each is
compared. Target (issue 13): with / without <= 1.3.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    from assetkit.default_library import default_library
    from assetkit.recipes.params import RecipeParams
    from assetkit.recipes.shards import write_recipes

    lib = default_library()
    times: dict[bool, list[float]] = {True: [], False: []}
    with tempfile.TemporaryDirectory() as tmp:
        write_recipes(lib, RecipeParams(n=1000, frames_per_identity=5), Path(tmp) / "warm")  # imports, pose classes
        for _ in range(args.repeats):
            for scene in (False, True):
                t = time.perf_counter()
                write_recipes(
                    lib, RecipeParams(n=args.n, frames_per_identity=5, scene_columns=scene), Path(tmp) / str(scene)
                )
                times[scene].append(time.perf_counter() - t)
    without, with_ = min(times[False]), min(times[True])
    for label, best, runs in (("without", without, times[False]), ("with", with_, times[True])):
        listed = ", ".join(f"{t:.2f}" for t in runs)
        print(f"sample --n {args.n:,} {label} scene columns: {best:.2f} s (runs {listed})")
    print(f"ratio with/without: {with_ / without:.2f} (target <= 1.3)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
