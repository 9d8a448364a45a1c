"""Benchmark of ``sample-poses`` on the paper-scale library (2,000,000 frames), against the
least a pose table of the same rows costs.

::

    python bench/bench_sample_poses.py [OUT_DIR] [--repeat 3] [--full]   # default /tmp/akbench

Each figure is one fresh process (interpreter start included) with its peak RSS
(``timing.timed``), runs alternating so load drifts hit both alike:

- ``assetkit sample-poses --n 100000`` and ``--n 1000000``;
- the baseline, ``bench/minimal_gather.py``: numpy + pyarrow only, reading the *same store rows*
  that run drew (taken from its output table) with sorted, coalesced ``os.preadv`` reads and
  writing the same Parquet columns; no weights, splicing, mirroring or expressions;
- the ratio of the best times, against the targets of issue 19 item 1 (<= 1.2x the baseline,
  <= 500 MiB peak at 100k rows; ``--n 1000000`` <= 700 MiB on a 4M-frame library is in
  ``bench_sampling_scale.py``), and the 1-min load average at the start and the end.

``--full`` adds the older figures (issue 3): ``classify-poses``, ``--n 10000000`` and a naive
per-sample loop extrapolated to 100,000 rows.
"""

from __future__ import annotations

import argparse
import json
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

BASELINE = [sys.executable, str(Path(__file__).parent / "minimal_gather.py")]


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


def baseline_plan(lib_root: Path, table: Path, plan_dir: Path) -> None:
    """What the baseline reads: the store rows, global frames and sequences of ``table``'s rows
    (an ``assetkit sample-poses`` output), per-sequence strings and the expression weights."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    from assetkit.library import Library
    from assetkit.poses.catalog import read_catalog
    from assetkit.poses.expressions import load_expression_bank
    from assetkit.poses.frames import FrameIndex
    from assetkit.poses.paths import classes_dir

    lib = Library(lib_root)
    catalog = read_catalog(lib)
    index = FrameIndex.open(lib, catalog)
    if len(index.segments) != 1:
        raise SystemExit("the baseline reads one frame-store segment; this library has several")
    t = pq.read_table(table, columns=["sequence_id", "frame"])
    ids = [e.sequence_id for e in index.sequences]
    seq = np.asarray(pc.index_in(t["sequence_id"], value_set=pc.cast(ids, "string")).to_numpy(), dtype=np.int64)
    frame = t["frame"].to_numpy()
    bank = load_expression_bank(lib, catalog)
    plan_dir.mkdir(parents=True, exist_ok=True)
    np.savez(
        plan_dir / "plan.npz",
        rows=index.start[seq] + frame,
        frames=index.offsets[seq] + frame,
        seq=seq,
        offsets=index.offsets,
        expression=bank.weights if bank is not None else np.zeros((1, 0), np.float32),
    )
    strings = {
        k: [getattr(e, k) for e in index.sequences]
        for k in ("dataset", "sequence_id", "source_file", "subject", "gender")
    }
    info = {
        "segment": str(index.store.dir / index.segments[0]),
        "classes": str(classes_dir(lib)),
        "strings": strings,
        "schema_from": str(table),
    }
    (plan_dir / "plan.json").write_text(json.dumps(info))


def compare(lib: Path, tables: Path, n: int, repeat: int) -> tuple[list[float], list[float], list[float], list[float]]:
    """Alternating runs of ``sample-poses --n n`` and the baseline on its rows: (walls, RSS) each."""
    out = tables / f"p{n}.parquet"
    ak_w, ak_r, base_w, base_r = [], [], [], []
    for rep in range(repeat):
        wall, rss = timed([*ASSETKIT, "sample-poses", "--library", str(lib), "--n", str(n), "--out", str(out)])
        ak_w.append(wall)
        ak_r.append(rss)
        if rep == 0:
            baseline_plan(lib, out, tables / f"plan{n}")
        wall, rss = timed([*BASELINE, str(tables / f"plan{n}"), str(tables / f"base{n}.parquet")])
        base_w.append(wall)
        base_r.append(rss)
        print(
            f"  run {rep + 1}: sample-poses {ak_w[-1]:6.2f} s {ak_r[-1]:5.0f} MiB | "
            f"minimal gather {base_w[-1]:6.2f} s {base_r[-1]:5.0f} MiB",
            flush=True,
        )
    return ak_w, ak_r, base_w, base_r


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", nargs="?", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--full", action="store_true", help="also classify-poses, 10M rows and the naive loop")
    args = ap.parse_args()
    out_dir = args.out_dir
    lib = sampling_library(out_dir)
    tables = out_dir / "tables"
    tables.mkdir(exist_ok=True)
    os.environ.setdefault("OMP_NUM_THREADS", "2")
    print(f"library {lib}; 1-min load average at start {os.getloadavg()[0]:.2f}")
    timed([*ASSETKIT, "classify-poses", "--library", str(lib)])  # classes in place (a no-op when current)
    for n, rss_target in ((100_000, 500), (1_000_000, None)):
        print(f"sample-poses --n {n:,} vs the minimal gather of the same rows ({args.repeat} alternating runs)")
        ak_w, ak_r, base_w, base_r = compare(lib, tables, n, args.repeat)
        ratio = min(ak_w) / min(base_w)
        target = f"target <= 1.2x, <= {rss_target} MiB" if rss_target else "no target at 2M frames (700 MiB at 4M)"
        print(
            f"  best: sample-poses {min(ak_w):.2f} s, peak {max(ak_r):.0f} MiB; minimal gather {min(base_w):.2f} s, "
            f"peak {max(base_r):.0f} MiB; time ratio {ratio:.2f}x ({target})"
        )
    if args.full:
        full(lib, tables)
    print(f"1-min load average at end {os.getloadavg()[0]:.2f}")
    return 0


def full(lib: Path, tables: Path) -> None:
    wall, rss = timed([*ASSETKIT, "classify-poses", "--library", str(lib)])
    print(f"classify-poses            {wall:7.2f} s   peak RSS {rss:7.0f} MiB   (target <= 90 s)")
    wall, rss = timed(
        [*ASSETKIT, "sample-poses", "--library", str(lib), "--n", "10000000", "--out", str(tables / "p10m.parquet")]
    )
    print(f"sample-poses --n 10000000 {wall:7.2f} s   peak RSS {rss:7.0f} MiB   (target < 2048 MiB)")
    (tables / "p10m.parquet").unlink()
    k = 3000
    naive = naive_loop(lib, k)
    print(f"naive per-sample loop     {naive:7.2f} s for {k:,} samples -> {naive * 100_000 / k:,.0f} s for 100,000")


if __name__ == "__main__":
    raise SystemExit(main())
