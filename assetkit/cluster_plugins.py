"""Worker plugins assetkit registers on a Dask cluster; imported only when a cluster is used
(it imports ``distributed``)."""

from __future__ import annotations

import contextlib
import importlib

from distributed import WorkerPlugin


class MainThreadImports(WorkerPlugin):
    """Import ``modules`` in each worker process's main thread, on every worker present and
    every worker that joins later (one replacing a killed worker).

    Why: pymeshlab first imported on a worker's task thread leaves the process to abort at
    exit (glibc "malloc_consolidate(): unaligned fastbin chunk detected"); imported first on
    the main thread it does not. Plugin ``setup`` runs on the worker's event loop, the main
    thread."""

    idempotent = True

    def __init__(self, modules: tuple[str, ...]):
        self.modules = tuple(modules)
        self.name = "assetkit-imports:" + ",".join(self.modules)

    def setup(self, worker) -> None:
        for module in self.modules:
            with contextlib.suppress(ImportError):  # a missing optional part fails in its task, with its reason
                importlib.import_module(module)


class QuietWorkerLogs(WorkerPlugin):
    """On the worker processes of a ``LocalCluster`` one command owns: only CRITICAL from
    ``distributed``'s loggers. When the command stops early (an error, Ctrl-C) the scheduler
    closes while a worker still runs a task, and the worker logs the lost heartbeat with a
    CommClosedError traceback on the user's terminal; the command reports its own errors, and
    task errors come back to it as results or exceptions. Not used on ``--scheduler`` clusters
    (their workers' logs are their operator's)."""

    idempotent = True
    name = "assetkit-quiet-worker-logs"

    def setup(self, worker) -> None:
        import logging

        logging.getLogger("distributed").setLevel(logging.CRITICAL)
