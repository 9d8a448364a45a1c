"""Benchmark of the texture domain; prints figures, asserts nothing.

1. Skin-tone statistics of 4096² 8-bit PNG albedos against plain OpenImageIO decoding of the
   same files in the same run. Target: decode time / statistics time >= 0.7 (statistics,
   which include their own decode, cost at most ~40% on top of the decode).
2. Full ingest of those files (hashing, copying, catalog), for reference.
3. Matching 100,000 faces against 1,000 body textures (filtered sampling with gender
   coherence and the colour-adjustment parameters). Target: within 2 s.

    python bench/bench_textures.py [--count 3] [--size 4096] [--dir /tmp/akbench-tex]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("COLOUR_SCIENCE__FILTER_USAGE_WARNINGS", "True")


def make_albedo(path: Path, size: int, seed: int) -> None:
    """A skin-like 8-bit sRGB PNG: smooth tone variation plus pixel noise (compresses like a scan)."""
    import OpenImageIO as oiio

    rng = np.random.default_rng(seed)
    base = np.array([200.0, 150.0, 120.0]) * rng.uniform(0.4, 1.1)
    coarse = rng.normal(0, 8, (17, 17, 3))
    idx = np.rint(np.linspace(0, 16, size)).astype(int)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(size, size, 3, "uint8"))
    rows = 256
    for y in range(0, size, rows):
        smooth = coarse[idx[y : y + rows]][:, idx]  # per chunk: bounded memory at 8K
        chunk = base + smooth + rng.normal(0, 4, (min(rows, size - y), size, 3))
        out.write_scanlines(y, y + chunk.shape[0], 0, np.clip(chunk, 0, 255).astype(np.uint8))
    out.close()


def plain_decode(path: Path) -> float:
    import OpenImageIO as oiio

    t = time.perf_counter()
    inp = oiio.ImageInput.open(str(path))
    px = inp.read_image(0, 0, 0, 3, "uint8")
    inp.close()
    assert px is not None and px.size
    return time.perf_counter() - t


def assetkit_stats(path: Path) -> float:
    from assetkit.textures.checks import measure_set

    t = time.perf_counter()
    measure_set({"albedo": path})
    return time.perf_counter() - t


def bench_stats(folder: Path, count: int, size: int) -> None:
    face = folder / f"src-{size}" / "face"
    face.mkdir(parents=True, exist_ok=True)
    files = []
    for i in range(count):
        p = face / f"t{i:02d}_albedo.png"
        if not p.exists():
            print(f"  writing {p} ...", flush=True)
            make_albedo(p, size, i)
        files.append(p)
    for p in files:
        p.read_bytes()  # warm the page cache so both sides decode from memory
    assetkit_stats(files[0])  # warm imports (colour-science, LUTs)
    decode, stats = [], []
    for p in files:  # interleaved, so drift affects both sides alike
        decode.append(plain_decode(p))
        stats.append(assetkit_stats(p))
    d, s = sum(decode), sum(stats)
    mb = sum(p.stat().st_size for p in files) / 2**20
    print(f"[stats] {count} x {size}x{size} 8-bit PNG ({mb:.0f} MiB)")
    print(f"  plain OpenImageIO decode : {d:7.2f} s  ({d / count * 1000:.0f} ms/file)")
    print(f"  assetkit statistics      : {s:7.2f} s  ({s / count * 1000:.0f} ms/file, decode included)")
    print(f"  ratio decode/statistics  : {d / s:7.2f}   (target >= 0.70)")
    import subprocess

    # VmHWM, not ru_maxrss: the latter carries the forking parent's peak across exec.
    code = (
        "import sys; from pathlib import Path; from assetkit.textures.checks import measure_set; "
        "measure_set({'albedo': Path(sys.argv[1])}); "
        "print([int(l.split()[1]) // 1024 for l in open('/proc/self/status') if l.startswith('VmHWM')][0])"
    )
    rss = subprocess.run([sys.executable, "-c", code, str(files[0])], capture_output=True, text=True, check=True)
    print(
        f"  peak RSS of statistics   : {int(rss.stdout.split()[-1]):7,} MiB (fresh process, incl. imports; "
        f"the decoded image alone would be {size * size * 3 / 2**20:,.0f} MiB)"
    )

    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library

    lib_dir = folder / f"lib-{size}"
    if lib_dir.exists():
        import shutil

        shutil.rmtree(lib_dir)
    t = time.perf_counter()
    report = ingest(Library(lib_dir), [face.parent], IngestOptions(workers=2))
    dt = time.perf_counter() - t
    print(f"  full ingest (2 workers)  : {dt:7.2f} s  ({report.counts}; hashing, copying, catalog included)")


def bench_matching(n_faces: int, n_bodies: int, n_rows: int) -> None:
    from assetkit.textures.index import TextureIndex
    from assetkit.textures.sample import sample_skin

    rng = np.random.default_rng(0)
    n = n_faces + n_bodies
    srgb = rng.uniform(30, 250, (n, 3))
    lab = np.column_stack([rng.uniform(20, 90, n), rng.uniform(5, 20, n), rng.uniform(5, 30, n)])
    idx = TextureIndex(
        library_root=Path("/nonexistent"),
        content_hash="sha256:bench",
        ids=np.array([f"face/f{i:06d}" for i in range(n_faces)] + [f"body/b{i:05d}" for i in range(n_bodies)]),
        region=np.array(["face"] * n_faces + ["body"] * n_bodies),
        gender=rng.choice(np.array(["male", "female", "neutral"]), n),
        monk=rng.integers(1, 11, n),
        srgb8_mean=srgb,
        lab_mean=lab,
        lab_std=rng.uniform(1, 4, (n, 3)),
        files={r: np.full(n, f"data/{r}.png") for r in ("albedo", "normal", "displacement", "bump", "mask")},
    )
    print(f"[matching] {n_rows:,} face rows against {n_bodies:,} body textures ({n_faces:,} faces in the index)")
    for metric, bound in (("redmean", 20.0), ("ciede2000", 3.0)):
        rows = n_rows if metric == "redmean" else n_rows // 10
        sample_skin(idx, 1000, rng=1, metric=metric, max_delta=bound)  # warm
        t = time.perf_counter()
        out = sample_skin(idx, rows, rng=1, metric=metric, max_delta=bound)
        dt = time.perf_counter() - t
        print(
            f"  {metric:<9} {rows:>7,} rows: {dt:6.2f} s ({rows / dt:,.0f} rows/s; "
            f"{out['within_bound'].mean():.1%} within {bound:g})"
            + ("   (target <= 2 s)" if metric == "redmean" else "")
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=3, help="number of albedos")
    ap.add_argument("--size", type=int, default=4096, help="albedo width and height")
    ap.add_argument("--dir", type=Path, default=Path("/tmp/akbench-tex"), help="work folder (cached files)")
    ap.add_argument("--faces", type=int, default=100_000)
    ap.add_argument("--bodies", type=int, default=1_000)
    ap.add_argument("--skip-stats", action="store_true")
    args = ap.parse_args(argv)
    if not args.skip_stats:
        bench_stats(args.dir, args.count, args.size)
    bench_matching(args.faces, args.bodies, args.faces)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**10
    print(f"peak RSS {rss:,.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
