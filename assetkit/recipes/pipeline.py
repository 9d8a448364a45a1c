"""Recipe rows composed on worker threads and handed over in row order.

:meth:`~assetkit.recipes.compose.RecipeSampler.rows` over a row range is a pure function of
the range (every draw is counter-based, :mod:`assetkit.rng`), so ranges — and the two halves
of a row, :meth:`~.compose.RecipeSampler.pose_columns` and
:meth:`~.compose.RecipeSampler.other_columns` — can be composed at the same time on several
threads; numpy and Arrow release the GIL for their array work, so two threads keep two cores
busy for much of it. What a consumer receives does not depend on timing or on the number of
threads: tables in row order, each of exactly the rows one :meth:`rows` call gives.

Each table handed over is one Parquet row group of :data:`CHUNK_ROWS` rows (but for the last).
Its pose columns are drawn for the whole chunk in one task: the frame-store gather coalesces
the reads of nearby frames, and in 8,192-row parts it made 2.3× the system calls. The other
columns are composed in parts of :data:`PART_ROWS` rows, whose temporaries (identity draws, the
skin search, outfits) are a quarter of a chunk's, which bounds the memory in flight; the pose
task is the longest, so it is started first and the parts fill the other thread.

The file must be the bytes one array per column gives. Parquet's column writer consumes each
chunk of a column in batches of 1024 levels (``write_batch_size``) and checks its page limit
after each batch: for a flat column a part's ``PART_ROWS`` values are a whole number of
batches, so its parts are handed over as they are (no copy); a fixed-size list's batches end
on a row boundary (``ceil(1024 / width)`` rows), which a part's end need not be, so list
columns are joined into one array. tests/test_recipes_pipeline.py checks the bytes against one
call per chunk.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .compose import RecipeSampler

CHUNK_ROWS = 1 << 15  # rows per table handed over (a Parquet row group): fixed, it shapes the bytes
PART_ROWS = 1 << 13  # rows composed at once; a multiple of 1024 (see the module docstring)
THREADS = 2  # composing threads (the machine's cores are shared with the Parquet writer's thread)


def chunks(
    start: int, stop: int, chunk_rows: int = CHUNK_ROWS, part_rows: int = PART_ROWS
) -> list[list[tuple[int, int]]]:
    """Rows ``[start, stop)`` cut into chunks of ``chunk_rows`` from ``start`` (the last may be
    shorter), each a list of parts ``(a, b)`` of ``part_rows`` from the chunk's start."""
    if chunk_rows < 1 or part_rows < 1:
        raise ValueError(f"chunk_rows and part_rows must be >= 1, got {chunk_rows}, {part_rows}")
    out = []
    for c0 in range(start, stop, chunk_rows):
        c1 = min(c0 + chunk_rows, stop)
        out.append([(a, min(a + part_rows, c1)) for a in range(c0, c1, part_rows)])
    return out


def chunk_tables(
    sampler: RecipeSampler,
    start: int,
    stop: int,
    *,
    threads: int = THREADS,
    chunk_rows: int = CHUNK_ROWS,
    part_rows: int = PART_ROWS,
) -> Iterator[Any]:
    """``pyarrow.Table`` s of rows ``[start, stop)``, one per chunk of :func:`chunks`, in row
    order; a chunk's pose task and parts run on ``threads`` threads (1: on the caller's).

    A chunk's tasks are started when the caller asks for it, not before: while the caller
    writes one chunk (a Parquet writer thread, :class:`assetkit.tables.BackgroundWrites`),
    the next is composed, and no more than these two are in memory."""
    from threadpoolctl import threadpool_limits

    schema = sampler.schema()
    # One BLAS thread for the whole loop (see RecipeSampler.rows), set once here: the limit is
    # process-wide, so threads entering and leaving it per part would undo each other's.
    with threadpool_limits(limits=1, user_api="blas"):
        pool: ThreadPoolExecutor | _OnCaller
        with ThreadPoolExecutor(threads, thread_name_prefix="assetkit-compose") if threads > 1 else _OnCaller() as pool:
            for chunk in chunks(start, stop, chunk_rows, part_rows):
                pose_f = pool.submit(sampler.pose_columns, chunk[0][0], chunk[-1][1])  # the longest task first
                other_fs = [pool.submit(sampler.other_columns, a, b) for a, b in chunk]
                table = _assembled(schema, pose_f.result(), [f.result() for f in other_fs])
                del pose_f, other_fs  # the parts' list arrays, joined into the table: not kept while it is written
                yield table


class _OnCaller:
    """The executor of ``threads=1``: each task runs when it is submitted, on the caller's
    thread (its error raised there, so no later part is composed)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any) -> Future:
        future: Future = Future()
        future.set_result(fn(*args))
        return future

    def __enter__(self) -> _OnCaller:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


def _assembled(schema, pose: dict, parts: list[dict]) -> Any:
    """The table of a chunk: its pose columns (one array each) and the other columns of its
    parts, flat ones as the columns' chunks, list ones joined (see the module docstring)."""
    import pyarrow as pa

    cols = []
    for field in schema:
        if field.name in pose:
            arrays = [pose[field.name]]
        else:
            arrays = [part[field.name] for part in parts]
            if pa.types.is_fixed_size_list(field.type) and len(arrays) > 1:
                arrays = [pa.concat_arrays(arrays)]
        cols.append(pa.chunked_array(arrays, field.type))
    return pa.Table.from_arrays(cols, schema=schema)
