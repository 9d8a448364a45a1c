"""Progress display for the CLI: rich bars on a terminal, plain lines elsewhere.

Rich prints only a final bar when stderr is not a terminal, so long ingests in CI logs would
show nothing; there :class:`PlainSink` prints a line per task every ``interval`` seconds.
"""

from __future__ import annotations

import contextlib
import sys
import time


class PlainTask:
    def __init__(self, sink: PlainSink, name: str, total: int | None, unit: str):
        self.sink, self.name, self.total, self.unit = sink, name, total, unit
        self.done = 0
        self.t0 = time.monotonic()
        self.last = self.t0

    def advance(self, n: int = 1) -> None:
        self.done += n
        now = time.monotonic()
        if now - self.last >= self.sink.interval:
            self.last = now
            self._line()

    def set_total(self, total: int) -> None:
        self.total = total

    def _line(self, final: bool = False) -> None:
        elapsed = time.monotonic() - self.t0
        of = f"/{self.total:,}" if self.total is not None else ""
        rate = self.done / elapsed if elapsed > 0 else 0.0
        state = "done" if final else "..."
        self.sink.stream.write(
            f"[{self.name}] {self.done:,}{of} {self.unit} {state} ({elapsed:.1f} s, {rate:,.0f} {self.unit}/s)\n"
        )
        self.sink.stream.flush()

    def __enter__(self) -> PlainTask:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.done:
            self._line(final=True)


class PlainSink:
    def __init__(self, stream=None, interval: float = 5.0):
        self.stream = stream or sys.stderr
        self.interval = interval

    def task(self, name: str, total: int | None = None, unit: str = "") -> PlainTask:
        return PlainTask(self, name, total, unit)

    def close(self) -> None:
        pass


class RichTask:
    def __init__(self, progress, name: str, total: int | None, unit: str):
        self.progress = progress
        self.id = progress.add_task(f"{name} ({unit})" if unit else name, total=total)

    def advance(self, n: int = 1) -> None:
        self.progress.advance(self.id, n)

    def set_total(self, total: int) -> None:
        self.progress.update(self.id, total=total)

    def __enter__(self) -> RichTask:
        return self

    def __exit__(self, *exc: object) -> None:
        pass


class RichSink:
    def __init__(self):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.progress = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=Console(stderr=True),
            transient=False,
        )
        self.progress.start()

    def task(self, name: str, total: int | None = None, unit: str = "") -> RichTask:
        return RichTask(self.progress, name, total, unit)

    def close(self) -> None:
        self.progress.stop()


@contextlib.contextmanager
def make_sink():
    """Context manager yielding the sink suited to stderr."""
    sink = RichSink() if sys.stderr.isatty() else PlainSink()
    try:
        yield sink
    finally:
        sink.close()
