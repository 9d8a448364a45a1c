"""Benchmark of ``classify-poses`` on the paper-scale library (2,000,000 frames), issue 19.3.

::

    python bench/bench_classify.py [OUT_DIR]     # default /tmp/akbench (built if missing)

Runs ``assetkit classify-poses`` as a fresh process twice, with 1 and with 2 BLAS/OpenMP
threads, prints wall time and peak RSS of each and whether the stored classes (``class.npy``,
``tpose_prob.npy``, ``model.npz``, ``meta.json``) are byte-identical. Baseline from the same
run: one pass over every frame that reads the pose column and computes the 6D features and
joint angles (the I/O and feature cost any classifier pays), as its own process. Target:
<= 30 s on 2 M frames. Wall and CPU seconds are printed with the 1-minute load average (CPU
seconds vary less on a shared machine); the last line gives the fitting method recorded with
the classes and the share of frames in T-pose classes.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from paper_library import DEFAULT_OUT, ensure_paper_library  # noqa: E402
from timing import measured  # noqa: E402

FILES = ("class.npy", "tpose_prob.npy", "model.npz", "meta.json")

BASELINE = """
import sys, numpy as np
from assetkit.library import Library
from assetkit.poses.features import body_6d, mean_joint_angle
from assetkit.poses.frames import FrameIndex
index = FrameIndex.open(Library(sys.argv[1]))
s = 0.0
for first, rows in index.iter_column("pose", 1 << 16):
    body = rows[:, 3:66]
    s += float(body_6d(body)[:, 0].sum()) + float(mean_joint_angle(body).sum())
print(s)
"""


def digest(folder: Path) -> str:
    h = hashlib.sha256()
    for name in FILES:
        h.update((folder / name).read_bytes())
    return h.hexdigest()


def main() -> None:
    out_dir = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_OUT
    lib = ensure_paper_library(out_dir).root
    # the CLI's entry point, so an assetkit on PYTHONPATH (not installed) is measured too
    base_cmd = [sys.executable, "-c", "import sys; from assetkit.cli import main; sys.argv[0] = 'assetkit'; main()"]
    from assetkit.library import Library
    from assetkit.poses.frames import FrameIndex

    frames = FrameIndex.open(Library(lib)).n_frames
    print(
        f"library: {lib} ({frames:,} frames); machine: {os.cpu_count()} cores, shared (load {os.getloadavg()[0]:.1f})"
    )
    wall_b, rss_b, cpu_b = measured([sys.executable, "-c", BASELINE, str(lib)])
    print(
        f"baseline feature pass      {wall_b:7.2f} s   peak RSS {rss_b:7.0f} MiB   CPU {cpu_b:6.2f} s   "
        f"(load {os.getloadavg()[0]:.1f})"
    )
    digests = {}
    for threads in ("1", "2"):
        os.environ["OMP_NUM_THREADS"] = os.environ["OPENBLAS_NUM_THREADS"] = threads
        wall, rss, cpu = measured([*base_cmd, "classify-poses", "--library", str(lib)])
        digests[threads] = digest(lib / "data" / "poses" / "classes")
        print(
            f"classify-poses ({threads} thread{'s' if threads != '1' else ' '}) {wall:7.2f} s   peak RSS {rss:7.0f} MiB"
            f"   CPU {cpu:6.2f} s   ({wall / wall_b:.2f}x the feature pass, CPU {cpu / cpu_b:.2f}x; target <= 30 s; "
            f"load {os.getloadavg()[0]:.1f})"
        )
    print(f"byte-identical for 1 and 2 threads: {digests['1'] == digests['2']}")
    meta = json.loads((lib / "data" / "poses" / "classes" / "meta.json").read_text())
    print(
        f"fit method {meta['fit_method']}; T-pose classes {meta['tpose_classes']} holding "
        f"{meta['tpose_share']:.1%} of the frames; end load {os.getloadavg()[0]:.1f}"
    )


if __name__ == "__main__":
    main()
