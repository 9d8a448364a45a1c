"""Benchmark of ``assetkit bundle`` and ``assetkit verify`` on the embedded default library.

::

    python bench/bench_bundle.py [OUT_DIR] [--n 100000]     # default /tmp/akbench-bundle

Recipes: ``assetkit sample --n N --usd`` (not timed). Each figure is one ``assetkit`` process
(interpreter start included): wall seconds, CPU seconds (user + system: on a shared, loaded
machine wall time overstates what the command costs) and peak RSS: ``bundle`` hard-linking (the bundle on the
library's filesystem), ``bundle --copy``, ``verify``, and, for scale, ``bundle`` of recipes
sampled without ``--usd`` (the bundle then authors the shards' USD itself). Baseline from the
same run: ``cp -a`` of the recipe folder (what copying the recipes alone costs). Target
(issue 14): a bundle of 100,000 recipes on the default library within 30 s.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path


def timed(cmd: list[str]) -> tuple[float, float, float]:
    """(wall s, CPU s, peak RSS MiB) of ``cmd`` as a child process."""
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {os.waitstatus_to_exitcode(status)}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("out_dir", nargs="?", type=Path, default=Path("/tmp/akbench-bundle"))
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--skip-usd-authoring", action="store_true", help="skip the recipes-without-USD case")
    args = ap.parse_args()
    out = args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    exe = [sys.executable, "-c", "from assetkit.cli import main; main()"]
    rec, rec_plain = out / "recipes", out / "recipes-plain"
    for folder, extra in ((rec, ["--usd"]), (rec_plain, [])):
        if args.skip_usd_authoring and folder is rec_plain:
            continue
        if not (folder / "manifest.json").is_file():
            subprocess.run([*exe, "sample", "--n", str(args.n), "--out", str(folder), *extra], check=True)
    size = sum(p.stat().st_size for p in rec.iterdir()) / 2**20
    print(f"recipes: {args.n:,} rows, {size:.0f} MiB with USD")
    base = out / "cp-baseline"
    shutil.rmtree(base, ignore_errors=True)
    wall, cpu, _ = timed(["cp", "-a", str(rec), str(base)])
    print(f"{'baseline: cp -a of the recipe folder':<42} {wall:6.2f} s  CPU {cpu:6.2f} s")
    shutil.rmtree(base, ignore_errors=True)
    cases = [("bundle (hard links)", rec, []), ("bundle --copy", rec, ["--copy"])]
    if not args.skip_usd_authoring:
        cases.append(("bundle, recipes without USD", rec_plain, []))
    for label, src, extra in cases:
        b = out / "bundle"
        shutil.rmtree(b, ignore_errors=True)
        wall, cpu, rss = timed([*exe, "bundle", str(src), "--out", str(b), *extra])
        print(f"{label:<42} {wall:6.2f} s  CPU {cpu:6.2f} s  peak RSS {rss:6.0f} MiB  (target <= 30 s)")
        if label == "bundle --copy":
            wall, cpu, rss = timed([*exe, "verify", str(b)])
            print(f"{'verify':<42} {wall:6.2f} s  CPU {cpu:6.2f} s  peak RSS {rss:6.0f} MiB")
    shutil.rmtree(out / "bundle", ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
