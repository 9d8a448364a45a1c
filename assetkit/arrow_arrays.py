"""Arrow arrays from numpy buffers and Python strings, without ``pa.array``.

pyarrow 26 imports pandas (0.3-1 s here) on the first ``pa.array(...)`` of anything — numpy
arrays included — and on compute functions handed Python scalars (``pa.scalar``, ``pc.cast``,
``pc.binary_join_element_wise(..., ":")``); ``pa.Array.from_buffers`` and ``pc.take`` do not. Hot
paths that only turn numpy columns into Arrow build them here, with the same values, nulls and
types ``pa.array`` gives (so the same Parquet bytes).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np


def from_numpy(values: np.ndarray, valid: np.ndarray | None = None) -> Any:
    """A ``pyarrow.Array`` of a 1-D numeric or bool array, sharing its buffer where it can;
    ``valid`` (same length, bool): False marks a null (as ``pa.array(values, mask=~valid)``)."""
    import pyarrow as pa

    arr = np.ascontiguousarray(values).reshape(-1)
    validity = None
    if valid is not None:
        valid = np.asarray(valid, dtype=bool).reshape(-1)
        if valid.shape != arr.shape:
            raise ValueError(f"valid has {valid.size} entries for {arr.size} values")
        validity = None if valid.all() else pa.py_buffer(_bits(valid))
    if arr.dtype == np.bool_:
        return pa.Array.from_buffers(pa.bool_(), arr.size, [validity, pa.py_buffer(_bits(arr))])
    if arr.dtype.byteorder == ">":
        arr = arr.astype(arr.dtype.newbyteorder("<"))
    return pa.Array.from_buffers(pa.from_numpy_dtype(arr.dtype), arr.size, [validity, pa.py_buffer(arr)])


def _bits(flags: np.ndarray) -> np.ndarray:
    """Arrow's bitmap of a bool array: one bit each, least significant first."""
    return np.packbits(flags, bitorder="little")


def fixed_float32(values: np.ndarray, width: int | None = None) -> Any:
    """A ``pyarrow.FixedSizeListArray`` of float32 lists of ``width`` (default: the columns of
    2-D ``values``), one per row of ``values``; the values cast to float32."""
    import pyarrow as pa

    v = np.ascontiguousarray(values, dtype=np.float32)
    return pa.FixedSizeListArray.from_arrays(from_numpy(v.reshape(-1)), v.shape[1] if width is None else width)


def strings(values: Sequence[str | None], empty_as_null: bool = False) -> Any:
    """A ``pyarrow.StringArray`` of Python strings (UTF-8); None is null, and so is ``""``
    with ``empty_as_null`` (an absent value in assetkit's tables)."""
    import pyarrow as pa

    encoded = [b"" if v is None else v.encode("utf-8") for v in values]
    valid = np.array([v is not None and not (empty_as_null and v == "") for v in values], dtype=bool)
    offsets = np.zeros(len(encoded) + 1, dtype=np.int64)
    np.cumsum([len(b) for b in encoded], out=offsets[1:])
    if offsets[-1] >= 2**31:
        raise ValueError("more than 2 GiB of strings in one array")
    data = b"".join(encoded)
    validity = None if valid.all() else pa.py_buffer(_bits(valid))
    return pa.Array.from_buffers(
        pa.string(), len(encoded), [validity, pa.py_buffer(offsets.astype(np.int32)), pa.py_buffer(data)]
    )


def repeat_string(value: str, n: int) -> Any:
    """A ``pyarrow.StringArray`` of ``n`` copies of ``value`` (one buffer, no per-row work)."""
    import pyarrow as pa

    b = value.encode("utf-8")
    if len(b) * n >= 2**31:
        raise ValueError("more than 2 GiB of strings in one array")
    offsets = np.arange(n + 1, dtype=np.int32) * np.int32(len(b))
    return pa.Array.from_buffers(pa.string(), n, [None, pa.py_buffer(offsets), pa.py_buffer(b * n)])


def to_numpy(column: Any) -> np.ndarray:
    """A numeric or bool ``pyarrow.Array`` / ``ChunkedArray`` without nulls as a numpy array
    (``np.asarray`` of a ``ChunkedArray`` would import pandas)."""
    import pyarrow as pa

    chunks = column.chunks if isinstance(column, pa.ChunkedArray) else [column]
    parts = [_values(c) for c in chunks]
    if not parts:
        return np.empty(0, dtype=column.type.to_pandas_dtype())
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def _values(array: Any) -> np.ndarray:
    """The values of one Arrow array from its data buffer (``Array.to_numpy`` imports pandas
    for anything it cannot view without a copy: booleans, for one)."""
    import pyarrow as pa

    kind = array.type
    boolean = pa.types.is_boolean(kind)
    if not (boolean or pa.types.is_integer(kind) or pa.types.is_floating(kind)):
        raise TypeError(f"to_numpy takes arrays of numbers or booleans, not {kind}")
    if array.null_count:
        raise ValueError("to_numpy takes arrays without nulls")
    n, offset, data = len(array), array.offset, array.buffers()[1]
    if data is None:  # an empty array may have no data buffer at all
        return np.empty(0, dtype=bool if boolean else kind.to_pandas_dtype())
    if boolean:
        return np.unpackbits(np.frombuffer(data, np.uint8), count=offset + n, bitorder="little")[offset:].astype(bool)
    return np.frombuffer(data, dtype=array.type.to_pandas_dtype(), count=offset + n)[offset:]


def pool() -> Any:
    """The Arrow memory pool of assetkit's hot paths: the system allocator (``malloc``).

    pyarrow's default pool is mimalloc, which hands freed pages back to the OS and faults them
    in again on the next allocation; here (a VM, where a first touch costs most) the 131
    string takes of a 32,768-row recipe chunk took 0.40 s from it and 0.06 s from this pool,
    and peak memory was lower too (docs/benchmarks.md). Only where memory comes from changes:
    the values, and so the bytes written, are the same."""
    import pyarrow as pa

    return pa.system_memory_pool()


def prefer_system_pool() -> None:
    """Make :func:`pool` the process's default Arrow pool from the start, if pyarrow is not
    imported yet (``ARROW_DEFAULT_MEMORY_POOL=system``, which a user's own setting overrides).
    For a command's process: unlike :func:`system_pool`, it also covers the allocations Arrow's
    C++ code makes from its own default (the Parquet writer's encoders among them), about
    90 MiB of the peak of ``sample --n 100000``."""
    import os
    import sys

    if "pyarrow" not in sys.modules:
        os.environ.setdefault("ARROW_DEFAULT_MEMORY_POOL", "system")


_POOL_LOCK = threading.Lock()
_pool_users = 0  # system_pool blocks open in this process (threads may overlap them)
_pool_before: Any = None  # the default pool before the first of them


@contextmanager
def system_pool() -> Iterator[None]:
    """Within the block, :func:`pool` is pyarrow's default pool (the implicit allocations of
    pyarrow calls: takes, concatenations; not the Parquet encoders' own C++ allocations, which
    only :func:`prefer_system_pool` reaches); the previous default once the last overlapping
    block (on any thread) has ended. Arrays keep the pool they were allocated from, so nothing
    made inside needs it after."""
    import pyarrow as pa

    global _pool_users, _pool_before
    with _POOL_LOCK:
        if _pool_users == 0:
            _pool_before = pa.default_memory_pool()
            pa.set_memory_pool(pool())
        _pool_users += 1
    try:
        yield
    finally:
        with _POOL_LOCK:
            _pool_users -= 1
            if _pool_users == 0:
                pa.set_memory_pool(_pool_before)
                _pool_before = None


def take(array: Any, indices: Any) -> Any:
    """``array[indices]`` (``pyarrow.compute.take``; numpy or Arrow integer indices), its
    buffers from :func:`pool`."""
    import pyarrow.compute as pc

    if isinstance(indices, np.ndarray):
        indices = from_numpy(np.asarray(indices, dtype=np.int64))
    return pc.take(array, indices, memory_pool=pool())
