"""Running independent tasks on a Dask cluster (``--workers N`` / ``--scheduler ADDRESS``).

assetkit uses ``dask.distributed`` as its engine, never a pool of its own, and keeps one rule:
**workers compute, one committer writes**. A task reads sources (or the library) and returns a
small result, or writes a large one as a file in a staging folder it is given; the process that
called :func:`map_ordered` (the committer) takes the results *in input order*, whatever order
the tasks finished in, and alone writes catalogs, tables and manifests under the library lock.
So the output is the same bytes for any number of workers and any completion order.

Workers need the library, the sources and the output folder at the same paths (one machine, or
a shared filesystem), and assetkit importable. A worker that dies is Dask's to handle: its tasks
are rescheduled on the others (``distributed.scheduler.allowed-failures``); a task that fails on
bad input returns that as its result (a per-file rejection), as without Dask.

Without either option nothing here runs and nothing imports ``distributed``.
"""

from __future__ import annotations

import contextlib
import logging
import warnings
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

from .errors import BadArgument, ClusterError
from .progress import NULL_PROGRESS, ProgressSink

# One core per worker process (threads_per_worker=1): libraries' own thread pools get one
# thread too, or N workers on N cores start N x cores threads. Dask already sets the BLAS and
# OpenMP ones (distributed.nanny.pre-spawn-environ); OpenImageIO's pool is assetkit's to set.
# Workers started by hand (``dask worker``) should get the same environment (docs/distributed.md).
_DASK_SET_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
WORKER_ENV = {"OPENIMAGEIO_THREADS": "1", **{name: "1" for name in _DASK_SET_THREADS}}

# What a LocalCluster's scheduler, nannies and worker processes read when they are created:
# - pre-spawn environment without Dask's MALLOC_TRIM_THRESHOLD_=65536, which turns off glibc's
#   dynamic mmap threshold, so every allocation over 128 KiB (a 1 MiB read buffer while
#   hashing, a numpy temporary of a 2K map) becomes mmap + page faults + munmap: measured +80-100 %
#   system time on hashing and texture statistics, the bulk of the 1-worker overhead;
# - no statistical profiler (a thread sampling every task's stack every 10 ms), which serves
#   the dashboard assetkit does not start;
# - slower housekeeping timers (event-loop tick 20 ms -> 1 s, system monitor 0.5 -> 2 s, memory
#   monitor 0.1 -> 1 s): with Dask's defaults an idle 2-worker cluster burns 66 ms of CPU per
#   second (scheduler and nannies 34, workers 32), 12 ms with these; over a long ingest that
#   was most of the remaining 1-worker overhead. A worker over its memory limit is stopped up
#   to a second later.
WORKER_CONFIG = {
    "distributed.nanny.pre-spawn-environ": {name: 1 for name in _DASK_SET_THREADS},
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
}

T = TypeVar("T")
R = TypeVar("R")


def check_cluster_options(workers: int | None, scheduler: str | None) -> None:
    """``--workers`` and ``--scheduler`` exclude each other; ``--workers`` is at least 1."""
    if workers is not None and scheduler is not None:
        raise BadArgument("--workers starts a local cluster and --scheduler names an existing one: give one")
    if workers is not None and workers < 1:
        raise BadArgument(f"--workers must be at least 1, got {workers}")
    if scheduler is not None and not scheduler.strip():
        raise BadArgument("--scheduler needs an address such as tcp://host:8786")


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None, timeout: float = 60.0) -> Iterator[Any]:
    """A ``distributed.Client``: on a new ``LocalCluster`` of ``workers`` single-threaded worker
    processes, or connected to the scheduler at ``scheduler``; ``None`` when neither is given
    (run in-process, today's behaviour). Closed (and the local cluster shut down) on exit."""
    check_cluster_options(workers, scheduler)
    if workers is None and scheduler is None:
        yield None
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - the [dask] extra is not installed
        raise BadArgument("--workers / --scheduler need dask.distributed: pip install 'assetkit[dask]'") from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=timeout)
        except OSError as exc:
            raise BadArgument(f"no Dask scheduler answers at {scheduler} ({exc})") from None
        try:
            with cluster_failures(scheduler):
                yield client
        finally:
            with _quiet_logs():
                client.close()
        return
    import dask

    with warnings.catch_warnings(), dask.config.set(WORKER_CONFIG):
        # no dashboard; the scheduler's HTTP health endpoint takes any free port, not 8787
        warnings.filterwarnings("ignore", message="Port 8787 is already in use")
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
            env=WORKER_ENV,
        )
    try:
        client = Client(cluster)
        from .cluster_plugins import QuietWorkerLogs

        client.register_plugin(QuietWorkerLogs())
        try:
            with cluster_failures(f"the local cluster of {workers} worker(s)"):
                yield client
        finally:
            with _quiet_logs():
                client.close()
    finally:
        with _quiet_logs():
            cluster.close()


@contextlib.contextmanager
def cluster_failures(where: str) -> Iterator[None]:
    """Raise the cluster's own failures inside the block as :class:`ClusterError` naming
    ``where`` (the scheduler address or the local cluster), so a command reports them as it
    reports any error: a task whose workers kept dying (``KilledWorker``, after Dask's
    retries), a cancelled task, a lost scheduler connection. A task's own exceptions (a full
    library disk, an ``AssetkitError``) pass through unchanged."""
    from concurrent.futures import CancelledError

    from distributed import KilledWorker
    from distributed.comm.core import CommClosedError

    try:
        yield
    except KilledWorker as exc:
        raise ClusterError(
            f"{where}: a task's workers died {_retries()} times running it ({exc}); "
            "a worker out of memory is the usual cause (fewer workers, or more memory each)"
        ) from None
    except CancelledError as exc:
        raise ClusterError(f"{where}: a task was cancelled ({exc or 'by the scheduler'})") from None
    except CommClosedError as exc:
        raise ClusterError(f"{where}: lost the connection to the scheduler ({exc})") from None


def _retries() -> int:
    import dask

    return int(dask.config.get("distributed.scheduler.allowed-failures")) + 1


@contextlib.contextmanager
def _quiet_logs() -> Iterator[None]:
    """``distributed`` and ``tornado`` log only CRITICAL meanwhile: closing a cluster whose
    workers are still busy (the command failed or was interrupted) logs closed comms
    (CommClosedError tracebacks) that say nothing to the user."""
    loggers = [logging.getLogger(n) for n in ("distributed", "tornado")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def import_on_workers(client: Any, modules: tuple[str, ...]) -> None:
    """Import ``modules`` in the main thread of every worker of ``client``'s cluster, present
    and future (:class:`assetkit.cluster_plugins.MainThreadImports`); registered once."""
    from .cluster_plugins import MainThreadImports

    client.register_plugin(MainThreadImports(modules))


def map_ordered(
    client: Any,
    fn: Callable[..., R],
    items: Sequence[T],
    *,
    progress: ProgressSink = NULL_PROGRESS,
    what: str = "tasks",
    unit: str = "task",
) -> list[R]:
    """``[fn(item) for item in items]``, on the cluster when ``client`` is given (one task per
    item), in-process otherwise; results always in the order of ``items``.

    An exception a task raises is raised here (tasks turn bad input into results themselves);
    a worker lost mid-task has its tasks rerun elsewhere by Dask.
    """
    if client is None:
        out = []
        with progress.task(what, total=len(items), unit=unit) as task:
            for item in items:
                out.append(fn(item))
                task.advance()
        return out
    from distributed import as_completed

    futures = client.map(fn, list(items), pure=False)
    with progress.task(what, total=len(items), unit=unit) as task:
        for _ in as_completed(futures):
            task.advance()
    return client.gather(futures)
