"""Arrow arrays from numpy buffers and Python strings, without ``pa.array``.

pyarrow 26 imports pandas (0.3-1 s here) on the first ``pa.array(...)`` of anything — numpy
arrays included — and on compute functions handed Python scalars (``pa.scalar``, ``pc.cast``,
``pc.binary_join_element_wise(..., ":")``); ``pa.Array.from_buffers`` and ``pc.take`` do not. Hot
paths that only turn numpy columns into Arrow build them here, with the same values and types
``pa.array`` gives (so the same Parquet bytes).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def from_numpy(values: np.ndarray) -> Any:
    """A ``pyarrow.Array`` of a 1-D numeric or bool array (no nulls), sharing its buffer where it can."""
    import pyarrow as pa

    arr = np.ascontiguousarray(values).reshape(-1)
    if arr.dtype == np.bool_:
        bits = np.packbits(arr, bitorder="little")  # Arrow booleans: one bit each, LSB first
        return pa.Array.from_buffers(pa.bool_(), arr.size, [None, pa.py_buffer(bits)])
    if arr.dtype.byteorder == ">":
        arr = arr.astype(arr.dtype.newbyteorder("<"))
    return pa.Array.from_buffers(pa.from_numpy_dtype(arr.dtype), arr.size, [None, pa.py_buffer(arr)])


def fixed_float32(values: np.ndarray, width: int | None = None) -> Any:
    """A ``pyarrow.FixedSizeListArray`` of float32 lists of ``width`` (default: the columns of
    2-D ``values``), one per row of ``values``; the values cast to float32."""
    import pyarrow as pa

    v = np.ascontiguousarray(values, dtype=np.float32)
    return pa.FixedSizeListArray.from_arrays(from_numpy(v.reshape(-1)), v.shape[1] if width is None else width)


def strings(values: Sequence[str]) -> Any:
    """A ``pyarrow.StringArray`` of Python strings (no nulls; UTF-8)."""
    import pyarrow as pa

    encoded = [v.encode("utf-8") for v in values]
    offsets = np.zeros(len(encoded) + 1, dtype=np.int64)
    np.cumsum([len(b) for b in encoded], out=offsets[1:])
    if offsets[-1] >= 2**31:
        raise ValueError("more than 2 GiB of strings in one array")
    data = b"".join(encoded)
    return pa.Array.from_buffers(
        pa.string(), len(encoded), [None, pa.py_buffer(offsets.astype(np.int32)), pa.py_buffer(data)]
    )


def take(array: Any, indices: np.ndarray) -> Any:
    """``array[indices]`` (``pyarrow.compute.take`` with numpy indices)."""
    import pyarrow.compute as pc

    return pc.take(array, from_numpy(np.asarray(indices, dtype=np.int64)))
