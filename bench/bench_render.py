"""Seconds per 256x256 image at 16 samples on the CPU (Cycles through Blender's USD importer).

    python bench/bench_render.py [OUT_DIR] [--images 4]

Samples recipes from the embedded default library, writes their scenes and renders them twice in
the same run: at 16 samples (assetkit's figure) and at 1 sample (the baseline: the fixed cost of
a scene — USD import, scene sync, BVH build — that no sample count removes). Per-image seconds are
measured inside the Blender process, from the start of the import to the written PNG; the one
Blender start-up per call is printed separately.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", nargs="?", default=None)
    ap.add_argument("--images", type=int, default=4)
    args = ap.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="assetkit-bench-render-"))

    from assetkit.default_library import resolve_library
    from assetkit.recipes.params import RecipeParams
    from assetkit.recipes.shards import write_recipes
    from assetkit.render import render_scenes
    from assetkit.scene import build_scenes

    lib = resolve_library(None)
    write_recipes(lib, RecipeParams(n=args.images, seed=0), out / "recipes")
    t0 = time.perf_counter()
    scenes = build_scenes(lib, out / "recipes", (0, args.images), out / "scenes")
    scene_s = (time.perf_counter() - t0) / args.images
    paths = [Path(s.path) for s in scenes]
    figures = {}
    for samples in (16, 1):
        t0 = time.perf_counter()
        results = render_scenes(paths, out / f"renders-{samples}", samples=samples)
        wall = time.perf_counter() - t0
        bad = [r.error for r in results if r.error]
        if bad:
            raise SystemExit(f"render failed: {bad[0]}")
        per = [r.seconds for r in results]
        figures[samples] = (statistics.median(per), wall - sum(per))
    print(f"scene build (incl. both validators): {scene_s:.2f} s per row")
    for samples, (median, startup) in figures.items():
        print(
            f"render 256x256, {samples:2d} samples, CPU: {median:.2f} s per image (median of {args.images}); "
            f"Blender start-up {startup:.1f} s per call"
        )
    print(f"ratio 16 / 1 samples: {figures[16][0] / figures[1][0]:.2f}")


if __name__ == "__main__":
    main()
