"""Timing one command as a fresh process tree: wall seconds and peak RSS (shared by the benchmarks)."""

from __future__ import annotations

import subprocess
import sys

RUNNER = (
    "import resource, subprocess, sys, time; t = time.perf_counter(); "
    "r = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL); "
    "w = time.perf_counter() - t; u = resource.getrusage(resource.RUSAGE_CHILDREN); "
    "print(r.returncode, w, u.ru_maxrss, u.ru_utime + u.ru_stime)"
)


# The CLI as a fresh interpreter (the console script exists only when assetkit is installed;
# the worktree runs it from PYTHONPATH).
ASSETKIT = [sys.executable, "-c", "from assetkit.cli import main; main()"]


def timed(cmd: list[str]) -> tuple[float, float]:
    """(wall seconds, peak RSS MiB) of ``cmd``, run under a fresh parent so RSS is its own."""
    wall, rss, _ = measured(cmd)
    return wall, rss


def measured(cmd: list[str]) -> tuple[float, float, float]:
    """(wall seconds, peak RSS MiB, CPU seconds user + system) of ``cmd`` and its children.
    On a loaded machine CPU seconds vary less than wall seconds (a process waiting for a core
    spends none), so the benchmarks print both."""
    out = subprocess.run([sys.executable, "-c", RUNNER, *cmd], capture_output=True, text=True, check=True)
    code, wall, rss_kib, cpu = out.stdout.split()
    if int(code) != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {code}")
    return float(wall), int(rss_kib) / 1024, float(cpu)
