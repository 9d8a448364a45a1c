"""Benchmark of environment ingest against plain OpenImageIO decoding of the same files.

::

    python bench/bench_environments.py [OUT_DIR] [--maps 100] [--width 2048]

Writes ``--maps`` synthetic latlong maps (2048 x 1024 half-float OpenEXR, zip, a sky gradient
with a sun and texel noise so they compress like captures) once, then in the same process and
run: (a) plain decoding — ``ImageInput.open`` + ``read_image`` of the RGB channels, as
OpenImageIO's Python binding does by default (float32 pixels), and also in the file's own type
(half: the least any ingest must decode, the stricter baseline) — and (b) ``assetkit.ingest``
of the folder into a fresh library (hashing, checks of every texel, statistics, thumbnail,
copy into the library, fsync, catalog). Decoding runs before and after ingest and the mean is
used, so a warming page cache favours neither. Modules both need are imported before timing.
Target (issue 13): decode time / ingest time >= 0.7. Ingest runs with its default two reader
threads; a two-thread decode is printed too, and the ratios of process CPU time. The 1-minute
load average is printed at the start and the end: on the shared 2-core machine wall times
swing by 2x with it.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def make_maps(folder: Path, count: int, width: int) -> list[Path]:
    from assetkit.environments.latlong import directions, write_map

    folder.mkdir(parents=True, exist_ok=True)
    h = width // 2
    v, u = np.mgrid[0:h, 0:width]
    d = directions(v, u, h, width).astype(np.float32)
    base = np.where((d[..., 1] > 0)[..., None], np.array([0.6, 0.8, 1.4], np.float32), np.float32(0.3))
    paths = []
    for k in range(count):
        path = folder / f"sky_{k:03d}.exr"
        paths.append(path)
        if path.exists():
            continue
        rng = np.random.default_rng(k)
        sun = rng.normal(size=3)
        sun[1] = abs(sun[1])
        sun /= np.linalg.norm(sun)
        rgb = base * (1 + 0.05 * rng.standard_normal((h, width, 1), dtype=np.float32))
        rgb[d @ sun.astype(np.float32) > np.float32(np.cos(np.radians(1.0)))] = 20000.0
        write_map(path, rgb, "half")
    return paths


def _decode(p: Path, pixel_type: str = "float") -> None:
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(p))
    # read_image's default type is float; "half" is the file's own (no conversion, faster)
    px = inp.read_image(0, 0, 0, 3, pixel_type)
    inp.close()
    assert px is not None


def decode_all(paths: list[Path], pixel_type: str = "float", threads: int = 1) -> tuple[float, float]:
    """(wall, CPU) seconds to decode every map: a plain loop, or ``threads`` decoding at once."""
    from concurrent.futures import ThreadPoolExecutor

    t, c = time.perf_counter(), time.process_time()
    if threads == 1:
        for p in paths:
            _decode(p, pixel_type)
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(_decode, paths, [pixel_type] * len(paths)))
    return time.perf_counter() - t, time.process_time() - c


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("out_dir", nargs="?", type=Path, default=Path("/tmp/akbench-env"))
    ap.add_argument("--maps", type=int, default=100)
    ap.add_argument("--width", type=int, default=2048)
    args = ap.parse_args()
    from assetkit.ingest import ingest
    from assetkit.ingest_types import IngestOptions
    from assetkit.library import Library

    src = args.out_dir / "src" / "environments"
    paths = make_maps(src, args.maps, args.width)
    size = sum(p.stat().st_size for p in paths) / 2**20
    lib_dir = args.out_dir / "lib"
    # Modules are imported before timing (a one-time cost of the process, not of the maps):
    # OpenImageIO for both, pxr and assetkit's environment ingest for ingest.
    import OpenImageIO  # noqa: F401
    import pxr.UsdLux  # noqa: F401

    import assetkit.environments.ingest  # noqa: F401

    load0 = os.getloadavg()[0]
    before = {k: decode_all(paths, k) for k in ("float", "half")}
    if lib_dir.exists():
        shutil.rmtree(lib_dir)
    t, c = time.perf_counter(), time.process_time()
    report = ingest(Library(lib_dir), [src.parent], IngestOptions())
    ingest_s, ingest_cpu = time.perf_counter() - t, time.process_time() - c
    assert report.counts == {"ingested": args.maps}, report.counts
    after = {k: decode_all(paths, k) for k in ("float", "half")}
    decode2 = decode_all(paths, "float", threads=2)[0]
    load1 = os.getloadavg()[0]
    print(
        f"{args.maps} maps {args.width}x{args.width // 2} half EXR, {size:.0f} MiB; "
        f"1-min load average {load0:.1f} at the start, {load1:.1f} at the end"
    )
    print(f"assetkit ingest:            {ingest_s:.2f} s ({args.maps / ingest_s:.1f} maps/s), CPU {ingest_cpu:.2f} s")
    for kind, label in (("float", "read_image() (float32)"), ("half", "read_image in half   ")):
        wall = (before[kind][0] + after[kind][0]) / 2
        cpu = (before[kind][1] + after[kind][1]) / 2
        print(
            f"plain decode, {label}: {wall:.2f} s (before {before[kind][0]:.2f}, after {after[kind][0]:.2f}), "
            f"CPU {cpu:.2f} s -> ratio decode/ingest {wall / ingest_s:.2f} (target >= 0.7), "
            f"CPU ratio {cpu / ingest_cpu:.2f}"
        )
    print(f"2-thread read_image() decode: {decode2:.2f} s; ratio {decode2 / ingest_s:.2f} (same parallelism as ingest)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
