"""Preview benchmarks: batched forward kinematics against a per-pose loop, a 64-cell contact sheet,
and map thumbnails with a box filter against OpenImageIO's default filter. Prints figures;
asserts nothing. Ratios are from the same run (the machine is shared).

    /work/main/.venv/bin/python bench/bench_preview.py [--poses 100000] [--res 1024]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from assetkit.preview.fk import approximate_skeleton, forward_kinematics
from assetkit.preview.sheet import Cell, png_bytes, render_cells


def best(fn, repeat: int = 3) -> float:
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return min(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, default=100_000)
    ap.add_argument("--res", type=int, default=1024)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    skel = approximate_skeleton()
    poses = rng.normal(0, 0.4, (args.poses, 54, 3))

    batched = best(lambda: forward_kinematics(poses, skel), 1)
    loop_n = min(2000, args.poses)
    loop = best(lambda: [forward_kinematics(p, skel) for p in poses[:loop_n]], 1) * args.poses / loop_n
    print(
        f"forward kinematics, {args.poses:,} poses: batched {batched:.2f} s, per-pose loop {loop:.2f} s "
        f"(extrapolated from {loop_n:,}); {loop / batched:.0f}x"
    )

    joints = forward_kinematics(poses[:64], skel, root=False)
    cells = [Cell(j, [f"#{i} dataset", "class 0 · not mirrored"], i % 9 == 0) for i, j in enumerate(joints)]
    sheet = best(lambda: png_bytes(render_cells(cells, skel.parents, 8, "bench")))
    print(f"contact sheet, 64 cells (1536x1270 PNG): {sheet:.3f} s")

    import OpenImageIO as oiio

    from assetkit.preview.images import map_thumbnail

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "albedo.png"
        px = (rng.uniform(0, 255, (args.res, args.res, 3))).astype(np.uint8)
        oiio.ImageBuf(px).write(str(path))
        box = best(lambda: map_thumbnail(path, "colour", "sRGB", 96))

        def default_filter():
            buf = oiio.ImageBuf(str(path))
            oiio.ImageBufAlgo.resize(buf, roi=oiio.ROI(0, 96, 0, 96, 0, 1, 0, 3)).get_pixels(oiio.FLOAT)

        lanczos = best(default_filter)
    print(
        f"thumbnail of a {args.res}x{args.res} map: box filter {box:.3f} s, OIIO default {lanczos:.3f} s; "
        f"{lanczos / box:.1f}x"
    )


if __name__ == "__main__":
    main()
