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
