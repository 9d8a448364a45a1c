"""Benchmark of pose classification and sampling on the paper-scale library (2,000,000 frames).

::

    python bench/bench_sample_poses.py [OUT_DIR]     # default /tmp/akbench (built if missing)

Prints, each measured as a separate ``assetkit`` process (interpreter start included) with its
peak RSS: ``classify-poses``; ``sample-poses --n 100000``; ``sample-poses --n 10000000``; and
a naive per-sample loop (pick a frame, load its source file, take the frame, append) timed on
a few thousand samples and extrapolated to 100,000, with the speed ratio of the two measured
in the same run. Targets (issue 3): sample 100k <= 5 s and < 1.5 GiB; classify <= 90 s;
10M rows < 2 GiB.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from paper_library import DEFAULT_FRAMES, DEFAULT_OUT, ensure_paper_library  # noqa: E402
from timing import ASSETKIT, timed  # noqa: E402


def sampling_library(out_dir: Path, frames: int = DEFAULT_FRAMES) -> Path:
    """A hard-linked copy of the paper library plus the default library's MANO and expression
    sources (the paper library has none), so splicing and expressions are on the measured path.

    ``out_dir`` must hold a paper library of ``frames`` frames or none (another size is refused,
    not rebuilt: one folder per size); the copy is rebuilt when the paper library changed."""
    from assetkit.default_library import poses as default_poses
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library

    paper = ensure_paper_library(out_dir, frames=frames)
    dest = out_dir / "sampling-library"
    stamp = paper.root / "paper-library.json"
    if not (dest / "catalogs" / "library.usda").is_file() or not same_stamp(stamp, dest):
        if dest.exists():
            shutil.rmtree(dest)
        subprocess.run(["cp", "-al", str(paper.root), str(dest)], check=True)
        extra = out_dir / "sampling-extra"
        if extra.exists():
            shutil.rmtree(extra)
        roots = default_poses.make_sources(extra, seed=1)
        report = ingest(Library(dest), [r for r in roots if r.name != "amass"], IngestOptions())
        assert report.ok, report.rejected
        shutil.copyfile(stamp, dest / "built-from.json")
    return dest


def same_stamp(stamp: Path, dest: Path) -> bool:
    """Whether ``dest`` was built from the paper library ``stamp`` describes (its build stamp)."""
    built = dest / "built-from.json"
    return built.is_file() and built.read_bytes() == stamp.read_bytes()


def naive_loop(lib_root: Path, samples: int, seed: int = 0) -> float:
    """Seconds for ``samples`` draws done one at a time from the source files."""
    from assetkit.library import Library
    from assetkit.poses.catalog import read_catalog
    from assetkit.poses.resample import resample_indices

    cat = read_catalog(Library(lib_root))
    seqs = cat.sorted_sequences()
    src_root = lib_root.parent / "sources" / "amass"
    counts = np.array([e.frame_count for e in seqs], dtype=np.float64)
    rng = np.random.default_rng(seed)
    rows = []
    t0 = time.perf_counter()
    for _ in range(samples):
        s = rng.choice(len(seqs), p=counts / counts.sum())
        e = seqs[s]
        with np.load(src_root / e.source_file, allow_pickle=False) as z:
            poses = z["poses"] if "poses" in z.files else None
            idx, _ = resample_indices(e.source_frame_count, e.source_fps, e.stored_fps)
            f = rng.integers(e.frame_count)
            rows.append(np.asarray(poses[idx[f]], dtype=np.float32) if poses is not None else None)
    return time.perf_counter() - t0


def main() -> int:
    out_dir = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_OUT
    lib = sampling_library(out_dir)
    tables = out_dir / "tables"
    tables.mkdir(exist_ok=True)
    os.environ.setdefault("OMP_NUM_THREADS", "2")
    print(f"library {lib}")
    wall, rss = timed([*ASSETKIT, "classify-poses", "--library", str(lib)])
    print(f"classify-poses            {wall:7.2f} s   peak RSS {rss:7.0f} MiB   (target <= 90 s)")
    fast = []
    for rep in range(3):
        wall, rss = timed(
            [*ASSETKIT, "sample-poses", "--library", str(lib), "--n", "100000", "--out", str(tables / "p100k.parquet")]
        )
        fast.append(wall)
        print(
            f"sample-poses --n 100000   {wall:7.2f} s   peak RSS {rss:7.0f} MiB   (run {rep + 1}; target <= 5 s, "
            "< 1536 MiB)"
        )
    wall, rss = timed(
        [*ASSETKIT, "sample-poses", "--library", str(lib), "--n", "10000000", "--out", str(tables / "p10m.parquet")]
    )
    print(f"sample-poses --n 10000000 {wall:7.2f} s   peak RSS {rss:7.0f} MiB   (target < 2048 MiB)")
    (tables / "p10m.parquet").unlink()
    k = 3000
    naive = naive_loop(lib, k)
    naive_100k = naive * 100_000 / k
    best = min(fast)
    print(
        f"naive per-sample loop     {naive:7.2f} s for {k:,} samples -> {naive_100k:,.0f} s for 100,000 (extrapolated)"
    )
    print(f"speed-up of sample-poses over the naive loop at 100,000 rows: {naive_100k / best:,.0f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
