"""Killing a Dask worker process while it runs a task (shared by the Dask tests)."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def kill_a_busy_worker(client: Any, poll: float = 0.005, timeout: float = 120.0) -> Iterator[list[int]]:
    """While the body runs, SIGKILL the first worker process seen processing a task. Yields the
    list the killed pid is put in (empty if no worker was seen busy); the caller asserts on it."""
    pids = client.run(os.getpid)  # {worker address: pid}
    killed: list[int] = []

    def kill_when_busy() -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not killed:
            for addr, keys in client.processing().items():  # {worker address: [task keys]}
                if keys and addr in pids:
                    os.kill(pids[addr], signal.SIGKILL)
                    killed.append(pids[addr])
                    return
            time.sleep(poll)

    killer = threading.Thread(target=kill_when_busy, daemon=True)
    killer.start()
    yield killed
    killer.join(10)
