"""Results of submitted tasks in input order, with a bounded number in flight.

One loop for a thread pool and for a Dask client alike: ``submit`` turns an item into anything
with ``.result()`` (a ``concurrent.futures.Future`` or a ``distributed.Future``). The consumer
sees results in the order of the items whatever order they finish in, so what it writes does
not depend on timing; at most ``window`` are submitted and not yet taken, which bounds memory
(or staged files) however many items there are.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Iterator
from typing import Any, TypeVar

T = TypeVar("T")


def in_order(submit: Callable[[T], Any], items: Iterable[T], window: int) -> Iterator[tuple[T, Any]]:
    """``(item, submit(item).result())`` for every item, in input order, at most ``window``
    (at least 1) submitted ahead of the one being taken. A task's exception is raised here."""
    pending: deque = deque()
    it = iter(items)
    for item in it:
        pending.append((item, submit(item)))
        if len(pending) >= max(1, window):
            break
    while pending:
        item, fut = pending.popleft()
        nxt = next(it, _END)
        if nxt is not _END:
            pending.append((nxt, submit(nxt)))  # type: ignore[arg-type]
        yield item, fut.result()


_END = object()
