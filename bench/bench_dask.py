"""Benchmark of the Dask paths (issue 16); prints figures, asserts nothing.

1. Texture ingest of COUNT SIZE² albedos: without Dask (1 reader thread), on a LocalCluster of
   1 worker (overhead against no Dask; target <= 10 %) and of 2 workers (speed-up; target >= 1.6
   on this 2-core machine for the CPU-bound decode and statistics).
2. QA hashing (the HashCache integrity.sha256 uses, no cache) of GIB GiB of library files,
   the same three ways (one reader thread without Dask; the files are read once first so every
   run hashes from the page cache: CPU-bound, as on a fast filesystem).
3. A model of the time at 8, 32 and 128 workers, from the measured per-task cost and the
   scheduler overhead per task: T(W) = serial part + ceil(tasks / W) * task cost + tasks * overhead.
   It assumes the sources are on a filesystem that serves W readers at once.

All figures come from one run (this machine is shared and noisy: compare ratios, not seconds).

    python bench/bench_dask.py [--count 200] [--size 2048] [--gib 2] [--dir /tmp/akbench-dask]
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
os.environ.setdefault("COLOUR_SCIENCE__FILTER_USAGE_WARNINGS", "True")

from bench_textures import make_albedo  # noqa: E402


def texture_root(folder: Path, count: int, size: int) -> Path:
    root = folder / f"tex-{count}x{size}"
    face = root / "face"
    face.mkdir(parents=True, exist_ok=True)
    for i in range(count):
        p = face / f"t{i:04d}_albedo.png"
        if not p.exists():
            make_albedo(p, size, i)
    for p in face.iterdir():
        p.read_bytes()  # page cache warm for every run alike
    return root


def ingest_once(root: Path, lib_dir: Path, client) -> float:
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library

    if lib_dir.exists():
        shutil.rmtree(lib_dir)
    t = time.perf_counter()
    report = ingest(Library(lib_dir), [root], IngestOptions(workers=1, client=client))
    dt = time.perf_counter() - t
    assert report.ok, report.rejected[:2]
    return dt


def hashing_library(folder: Path, gib: float) -> tuple[Path, list[str]]:
    """A folder of ~``gib`` GiB in 64 MiB files, read once (page cache warm)."""
    root = folder / "hash-lib"
    rels = []
    rng = np.random.default_rng(0)
    for i in range(int(gib * 16)):
        rel = f"data/blobs/blob-{i:03d}.bin"
        path = root / rel
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(rng.bytes(64 << 20))
        path.read_bytes()
        rels.append(rel)
    return root, rels


def qa_once(lib_root: Path, rels: list[str], client) -> float:
    """QA's hashing (the HashCache integrity.sha256 uses), without its cache."""
    from assetkit.library import Library
    from assetkit.qa.hashcache import MISSING, HashCache

    t = time.perf_counter()
    digests = HashCache(Library(lib_root), workers=1, use_cache=False, client=client).hashes(rels)
    dt = time.perf_counter() - t
    assert MISSING not in digests.values()
    return dt


def task_overhead(client, n: int = 400) -> float:
    """Seconds of scheduler round trip per (empty) task, from n tasks on the cluster."""
    from assetkit.cluster import map_ordered

    map_ordered(client, abs, list(range(20)))  # warm
    t = time.perf_counter()
    map_ordered(client, abs, list(range(n)))
    return (time.perf_counter() - t) / n


def model(serial: float, tasks: int, task_cost: float, overhead: float) -> str:
    parts = []
    for w in (8, 32, 128):
        t = serial + math.ceil(tasks / w) * task_cost + tasks * overhead
        parts.append(f"{w} workers {t:7.1f} s")
    return ", ".join(parts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=200, help="texture sets (albedos)")
    ap.add_argument("--size", type=int, default=2048, help="albedo width and height")
    ap.add_argument("--gib", type=float, default=2.0, help="GiB of stored files for the QA hashing run")
    ap.add_argument("--dir", type=Path, default=Path("/tmp/akbench-dask"), help="work folder (cached sources)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from assetkit.cluster import dask_client

    args.dir.mkdir(parents=True, exist_ok=True)
    root = texture_root(args.dir, args.count, args.size)
    lib_root, rels = hashing_library(args.dir, args.gib)
    print(f"machine: {os.cpu_count()} cores; {args.count} x {args.size}^2 albedos; {args.gib:g} GiB to hash")

    alone_ing = ingest_once(root, args.dir / "lib-none", None)
    alone_qa = qa_once(lib_root, rels, None)
    files = len(rels)
    results = {}
    for w in (1, 2):
        with dask_client(workers=w) as client:
            ingest_once(root, args.dir / f"lib-w{w}", client)  # warm the workers (imports, LUTs)
            results[w] = (
                ingest_once(root, args.dir / f"lib-w{w}", client),
                qa_once(lib_root, rels, client),
                task_overhead(client),
            )
    (i1, q1, o1), (i2, q2, o2) = results[1], results[2]
    print(f"[texture ingest]  no Dask {alone_ing:7.2f} s | 1 worker {i1:7.2f} s | 2 workers {i2:7.2f} s")
    print(f"  overhead at 1 worker vs no Dask: {i1 / alone_ing - 1:+.1%} (target <= +10 %)")
    print(f"  speed-up 2 vs 1 worker: {i1 / i2:.2f}x (target >= 1.6)")
    print(f"[QA hashing, {files} files]  no Dask {alone_qa:7.2f} s | 1 worker {q1:7.2f} s | 2 workers {q2:7.2f} s")
    print(f"  overhead at 1 worker vs no Dask: {q1 / alone_qa - 1:+.1%}; speed-up 2 vs 1 worker: {q1 / q2:.2f}x")
    print(f"[scheduler] round trip per task: {o1 * 1000:.1f} ms (1 worker), {o2 * 1000:.1f} ms (2 workers)")
    # per-task cost from the 1-worker run; the serial part (walk, catalog write) from the gap
    tex_task = i1 / args.count
    print(f"[model, texture ingest of {args.count} sets, {tex_task * 1000:.0f} ms per set]")
    print(f"  {model(0.0, args.count, tex_task, o1)}")
    print(f"  for 100,000 sets: {model(0.0, 100_000, tex_task, o1)}")
    hash_task = q1 / max(1, math.ceil(files / 4))
    print(f"[model, QA hashing in 256 MiB tasks ({hash_task:.2f} s each), 10 TiB]")
    print(f"  {model(0.0, 40_960, hash_task, o1)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
