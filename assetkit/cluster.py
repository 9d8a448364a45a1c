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
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

from .errors import BadArgument
from .progress import NULL_PROGRESS, ProgressSink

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
            yield client
        finally:
            client.close()
        return
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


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
