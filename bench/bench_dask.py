"""Benchmark of the Dask paths (issue 16): every figure in one run; prints, asserts nothing.

1. Texture ingest of COUNT SIZE² albedos: without Dask (1 reader thread), on a LocalCluster of
   1 worker (overhead against no Dask; target <= +10 %) and of 2 workers (speed-up over 1
   worker; target >= 1.6 on this 2-core machine for the CPU-bound decode and statistics).
2. QA hashing (the HashCache integrity.sha256 uses, no cache) of GIB GiB of library files in
   64 MiB files, the same three ways (page cache warm: CPU-bound, as on a fast filesystem).
3. Per-task costs (the workers' own compute time per task, from Dask's task stream), the
   scheduler's cost per task (throughput of empty tasks) and one round trip (latency), the
   cluster's start-up (reported apart: a command pays it once), and the committer's serial part
   S = T(1 worker) - sum of task compute - tasks x scheduler cost.
4. The model T(n) = max(S + C / n + N x o, S + N x p) (C: summed task compute, N tasks, o:
   scheduler cost per task, p: the committing process's CPU per task), checked against the
   measured 2-worker time, and its prediction at 8, 32 and 128
   workers for this run and for a large library (see docs/distributed.md for its assumptions).

Each timed run follows a small warm-up on the same cluster (worker imports, OIIO plugins),
so start-up is not counted in it. Load averages are printed at the start, before each figure
and at the end: this machine is shared, so compare the ratios of one run, not seconds.

    python bench/bench_dask.py [--count 200] [--size 2048] [--gib 2] [--dir /tmp/akbench-dask]

The sources are generated on first use (on both cores) and kept in --dir for the next run.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("COLOUR_SCIENCE__FILTER_USAGE_WARNINGS", "True")

from bench_textures import make_albedo  # noqa: E402

WORKER_COUNTS = (8, 32, 128)


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load {one:.2f} (1 min) {five:.2f} (5 min)"


def _albedo(args: tuple[Path, int, int]) -> None:
    make_albedo(*args)


def texture_root(folder: Path, count: int, size: int, name: str = "") -> Path:
    """``count`` albedos in ``<folder>/tex-<count>x<size>/face/`` (made once, in parallel)."""
    root = folder / (name or f"tex-{count}x{size}")
    face = root / "face"
    face.mkdir(parents=True, exist_ok=True)
    todo = [(face / f"t{i:04d}_albedo.png", size, i) for i in range(count)]
    todo = [t for t in todo if not t[0].exists()]
    if todo:
        print(f"  generating {len(todo)} albedos of {size}^2 in {face} (once)", flush=True)
        with ProcessPoolExecutor(os.cpu_count() or 1) as pool:
            list(pool.map(_albedo, todo))
    for p in face.iterdir():
        p.read_bytes()  # page cache warm for every run alike
    return root


def hashing_library(folder: Path, gib: float) -> tuple[Path, list[str]]:
    """A folder of ~``gib`` GiB in 64 MiB files, read once (page cache warm)."""
    root = folder / "hash-lib"
    rels = []
    rng = np.random.default_rng(0)
    for i in range(max(1, int(gib * 16))):
        rel = f"data/blobs/blob-{i:03d}.bin"
        path = root / rel
        if not path.exists() or path.stat().st_size != 64 << 20:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(rng.bytes(64 << 20))
        path.read_bytes()
        rels.append(rel)
    return root, rels


def ingest_once(root: Path, lib_dir: Path, client) -> float:
    from assetkit.ingest import IngestOptions, ingest
    from assetkit.library import Library

    if lib_dir.exists():
        shutil.rmtree(lib_dir)
    t = time.perf_counter()
    report = ingest(Library(lib_dir), [root], IngestOptions(workers=1, client=client))
    dt = time.perf_counter() - t
    assert report.ok, report.rejected[:2]
    shutil.rmtree(lib_dir)
    return dt


def qa_once(lib_root: Path, rels: list[str], client) -> float:
    """QA's hashing (the HashCache integrity.sha256 uses), without its cache."""
    from assetkit.library import Library
    from assetkit.qa.hashcache import MISSING, HashCache

    t = time.perf_counter()
    digests = HashCache(Library(lib_root), workers=1, use_cache=False, client=client).hashes(rels)
    dt = time.perf_counter() - t
    assert MISSING not in digests.values()
    return dt


@dataclass
class Run:
    wall: float  # seconds, the whole call
    cpu: float  # CPU seconds of this process and (on a cluster) of every worker process
    tasks: int = 0  # cluster tasks it ran
    compute: float = 0.0  # seconds of task compute summed over the workers (wall, on the worker)
    own_cpu: float = 0.0  # CPU seconds of this process alone: committer, client, scheduler, nannies


def _own_cpu() -> float:
    t = os.times()
    return t.user + t.system


def _cpu_seconds(client=None) -> float:
    """User + system CPU seconds of this process, plus every worker process of ``client``."""
    if client is None:
        return _own_cpu()
    return _own_cpu() + sum(w.user + w.system for w in client.run(os.times).values())


def timed(fn, *args) -> Run:
    """``fn(*args, None)`` in this process: wall and CPU seconds."""
    cpu = _cpu_seconds()
    wall = fn(*args, None)
    return Run(wall, _cpu_seconds() - cpu)


def timed_on_cluster(client, fn, *args) -> Run:
    """``fn(*args, client)`` with Dask's task stream recording each task's compute time, and
    the CPU seconds of this process and the workers (a figure the machine's load barely moves)."""
    from distributed import get_task_stream

    cpu, own = _cpu_seconds(client), _own_cpu()
    with get_task_stream(client) as ts:
        wall = fn(*args, client)
    own = _own_cpu() - own
    cpu = _cpu_seconds(client) - cpu
    compute = [sum(s["stop"] - s["start"] for s in rec["startstops"] if s["action"] == "compute") for rec in ts.data]
    return Run(wall, cpu, len(compute), float(sum(compute)), own)


def scheduler_costs(client, n: int = 500) -> tuple[float, float]:
    """(seconds of scheduler cost per task, from the throughput of ``n`` empty tasks; seconds
    of one task's round trip, submit to result, median of 20)."""
    from assetkit.cluster import map_ordered

    map_ordered(client, abs, list(range(-20, 0)))  # warm
    t = time.perf_counter()
    map_ordered(client, abs, list(range(-n, 0)))
    per_task = (time.perf_counter() - t) / n
    trips = []
    for i in range(20):
        t = time.perf_counter()
        client.submit(abs, -i - 1, pure=False).result()
        trips.append(time.perf_counter() - t)
    return per_task, float(np.median(trips))


def model(serial: float, compute: float, tasks: int, overhead: float, workers: int, committer: float = 0.0) -> float:
    """T(n) = S + C / n + N x o, but never less than one task's cost after S, nor than the
    committing process's own work, N x ``committer`` (its CPU seconds per task: results taken,
    folders renamed, plus the scheduler it hosts), after S."""
    spread = serial + max(compute / workers, compute / max(tasks, 1)) + tasks * overhead
    return max(spread, serial + tasks * committer)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=200, help="texture sets (albedos)")
    ap.add_argument("--size", type=int, default=2048, help="albedo width and height")
    ap.add_argument("--gib", type=float, default=2.0, help="GiB of stored files for the QA hashing run")
    ap.add_argument("--dir", type=Path, default=Path("/tmp/akbench-dask"), help="work folder (cached sources)")
    args = ap.parse_args(argv)
    from assetkit.cluster import dask_client

    started = time.perf_counter()
    print(f"start: {load()}; {os.cpu_count()} cores", flush=True)
    args.dir.mkdir(parents=True, exist_ok=True)
    root = texture_root(args.dir, args.count, args.size)
    warm_root = texture_root(args.dir, 4, 256, name="tex-warm")
    lib_root, rels = hashing_library(args.dir, args.gib)
    print(f"inputs: {args.count} x {args.size}^2 albedos; {len(rels)} x 64 MiB = {len(rels) / 16:g} GiB to hash")

    ingest_once(warm_root, args.dir / "lib-warm", None)  # this process's imports, like the workers' warm-up
    qa_once(lib_root, rels[:1], None)
    print(f"[no Dask] {load()}", flush=True)
    none_ing = timed(ingest_once, root, args.dir / "lib")
    none_qa = timed(qa_once, lib_root, rels)
    runs: dict[int, tuple[Run, Run, float, float, float]] = {}
    for w in (1, 2):
        print(f"[{w} worker{'s' if w > 1 else ''}] {load()}", flush=True)
        t = time.perf_counter()
        with dask_client(workers=w) as client:
            client.wait_for_workers(w, timeout=120)
            startup = time.perf_counter() - t
            ingest_once(warm_root, args.dir / "lib-warm", client)
            qa_once(lib_root, rels[:w], client)
            ing = timed_on_cluster(client, ingest_once, root, args.dir / "lib")
            qa = timed_on_cluster(client, qa_once, lib_root, rels)
            per_task, trip = scheduler_costs(client)
        runs[w] = (ing, qa, per_task, trip, startup)
    (i1, q1, o1, r1, s1), (i2, q2, o2, r2, s2) = runs[1], runs[2]
    print(f"end of runs: {load()}")

    def report(what: str, none: Run, one: Run, two: Run, target: bool) -> tuple[float, float, int, float]:
        print(f"\n{what}")
        print(f"  wall: no Dask {none.wall:8.2f} s | 1 worker {one.wall:8.2f} s | 2 workers {two.wall:8.2f} s")
        print(f"  CPU:  no Dask {none.cpu:8.2f} s | 1 worker {one.cpu:8.2f} s | 2 workers {two.cpu:8.2f} s (all)")
        over_wall, over_cpu = one.wall / none.wall - 1, one.cpu / none.cpu - 1
        print(f"  overhead at 1 worker vs no Dask: wall {over_wall:+.1%}, CPU {over_cpu:+.1%} (target <= +10 %)")
        t = " (target >= 1.6)" if target else ""
        print(f"  speed-up 2 workers vs 1: {one.wall / two.wall:.2f}x{t}; vs no Dask: {none.wall / two.wall:.2f}x")
        per = one.compute / max(one.tasks, 1)
        print(
            f"  tasks {one.tasks}; compute per task {per * 1000:.1f} ms (1 worker), "
            f"{two.compute / max(two.tasks, 1) * 1000:.1f} ms (2 workers: > 1 worker means the cores are shared)"
        )
        use1, use2 = one.compute / one.wall, two.compute / (2 * two.wall)
        print(
            f"  workers busy {use1:.0%} (1 worker), {use2:.0%} (2 workers) of the wall time: near 100 % with a"
            " speed-up short of 2 means the tasks ran slower (cores shared), not that Dask left workers idle"
        )
        serial = max(0.0, one.wall - one.compute - one.tasks * o1)
        print(
            f"  serial part S (walk, committer, catalog) {serial:.2f} s = {serial / one.wall:.0%} of the 1-worker time"
        )
        p = one.own_cpu / max(one.tasks, 1)
        print(
            f"  committing process (committer, client, scheduler, nannies): {p * 1000:.1f} ms CPU per task; "
            f"bounds the speed-up at {per / max(p, 1e-9):.0f}x"
        )
        pred2 = model(serial, one.compute, one.tasks, o1, 2, p)
        print(f"  model T(n) = S + C/n + N*o: T(2) predicted {pred2:.2f} s, measured {two.wall:.2f} s")
        print(
            "  predicted: "
            + ", ".join(f"{n} workers {model(serial, one.compute, one.tasks, o1, n, p):.2f} s" for n in WORKER_COUNTS)
        )
        return serial, per, one.tasks, p

    s_ing, per_ing, n_ing, p_ing = report(f"[texture ingest, {args.count} x {args.size}^2]", none_ing, i1, i2, True)
    s_qa, per_qa, n_qa, p_qa = report(f"[QA hashing, {len(rels) / 16:g} GiB]", none_qa, q1, q2, True)
    print("\n[scheduler]")
    print(f"  cost per task (throughput of 500 empty tasks): {o1 * 1000:.2f} ms (1 worker), {o2 * 1000:.2f} ms (2)")
    print(f"  one round trip (submit -> result, median): {r1 * 1000:.2f} ms (1 worker), {r2 * 1000:.2f} ms (2)")
    print(f"  cluster start-up (not in the figures above): {s1:.2f} s (1 worker), {s2:.2f} s (2)")

    print(
        "\n[model at scale] T(n) = max(S + C/n + N*o, S + N*p), S scaled with the task count, o and p from the"
        " 1-worker run"
    )
    big_sets = 100_000
    s_big = s_ing * big_sets / max(n_ing, 1)
    print(
        f"  texture ingest of {big_sets:,} {args.size}^2 sets ({per_ing * 1000:.0f} ms each, committer "
        f"{s_big / big_sets * 1000:.1f} ms per set):"
    )
    print(
        "    "
        + ", ".join(
            f"{n} workers {model(s_big, per_ing * big_sets, big_sets, o1, n, p_ing) / 60:.1f} min"
            for n in WORKER_COUNTS
        )
    )
    tib_tasks = 10 * 4 * 1024  # 10 TiB in 256 MiB tasks
    per_batch = per_qa  # a QA task hashes 256 MiB (4 of the 64 MiB files)
    s_tib = s_qa * tib_tasks / max(n_qa, 1)
    print(
        f"  QA hashing of 10 TiB in {tib_tasks:,} tasks of 256 MiB ({per_batch:.2f} s each; needs a filesystem "
        f"serving n x {256 / max(per_batch, 1e-9):.0f} MiB/s):"
    )
    print(
        "    "
        + ", ".join(
            f"{n} workers {model(s_tib, per_batch * tib_tasks, tib_tasks, o1, n, p_qa) / 60:.1f} min"
            for n in WORKER_COUNTS
        )
    )
    print(f"\nend: {load()}; the whole benchmark took {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
