"""Chosen rows of an ``.npy`` file read with positioned reads (``os.preadv``), not a memory map.

A random gather through a memory map costs resident memory for every page it touches, and the
kernel maps pages *around* each fault too (fault-around, 64 KiB by default): 100,000 random
rows of a 1.3 GB pose column left ~500 MiB of the file resident in the sampler. Reading the rows
into our own buffers costs their bytes only, whatever the size of the file.

Reads are coalesced: sorted rows less than :data:`GAP_BYTES` apart are read as one span (a
system call costs about as much as copying a few KiB from the page cache), and spans are read
into a staging buffer of :data:`STAGE_BYTES` that mirrors one aligned block of the file, so the
memory of a gather is bounded whatever the rows asked for.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import LibraryError

GAP_BYTES = 4096  # rows closer than this are read in one span (the gap is read and dropped)
STAGE_BYTES = 4 << 20  # staging buffer: one aligned block of the file at a time


class NpyRows:
    """Read access to the rows of one C-ordered ``.npy`` file through an open descriptor.

    ``dtype``, ``shape`` as ``np.load`` gives them; ``offset`` is where row 0 starts. The
    descriptor stays open until :meth:`close`, so the rows stay readable after the file is
    unlinked (as a mapping would)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            with open(self.path, "rb") as fh:
                version = np.lib.format.read_magic(fh)
                if version == (1, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
                elif version == (2, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
                else:
                    raise ValueError(f"npy format version {version} is not read here")
                self.offset = fh.tell()
            self.fd = os.open(self.path, os.O_RDONLY)
        except (OSError, ValueError) as exc:
            raise LibraryError(f"frame-store column is unreadable ({exc})", path=self.path) from None
        if fortran or dtype.hasobject:
            os.close(self.fd)
            raise LibraryError("column is not a C-ordered numeric .npy array", path=self.path)
        self.dtype: np.dtype = dtype
        self.shape: tuple[int, ...] = tuple(shape)
        self.row_shape = self.shape[1:]
        self.row_bytes = int(dtype.itemsize * int(np.prod(self.row_shape, dtype=np.int64)))

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1

    def __del__(self) -> None:
        try:
            self.close()
        except (OSError, AttributeError):
            pass

    def _read_into(self, buf: memoryview, offset: int) -> None:
        done = os.preadv(self.fd, [buf], offset)
        while done < len(buf):  # a regular file reads short only at its end (or past 2 GiB per call)
            got = os.preadv(self.fd, [buf[done:]], offset + done)
            if got == 0:
                raise LibraryError(
                    f"file ends at byte {offset + done}, {len(buf) - done} bytes short: truncated?", path=self.path
                )
            done += got

    def read(self, start: int, stop: int) -> np.ndarray:
        """Rows ``[start, stop)`` as a new array."""
        if not 0 <= start <= stop <= self.shape[0]:
            raise IndexError(f"rows {start}..{stop} outside 0..{self.shape[0]} of {self.path}")
        out = np.empty((stop - start, *self.row_shape), dtype=self.dtype)
        if out.size:
            self._read_into(out.data.cast("B"), self.offset + start * self.row_bytes)
        return out

    def take(self, rows: np.ndarray, out: np.ndarray | None = None, where: np.ndarray | None = None) -> np.ndarray:
        """Rows ``rows`` (m,) int, **ascending** (repeats allowed) of the file.

        Without ``out``: a new (m, *row_shape) array. With ``out``: row ``rows[i]`` is written
        to ``out[where[i]]`` (``where`` (m,) int; default ``i``), and ``out`` is returned.
        """
        rows = np.asarray(rows, dtype=np.int64)
        m = rows.size
        if out is None:
            out = np.empty((m, *self.row_shape), dtype=self.dtype)
        if m == 0:
            return out
        if rows[0] < 0 or rows[-1] >= self.shape[0]:
            raise IndexError(f"rows outside 0..{self.shape[0]} of {self.path}")
        rb = self.row_bytes
        gap = GAP_BYTES // rb
        cap = max(STAGE_BYTES // rb, 1)  # rows per aligned block, the staging buffer's size
        block = rows // cap
        # Runs: sorted rows at most ``gap`` rows apart, never crossing a block boundary.
        brk = np.flatnonzero((np.diff(rows) > gap + 1) | (np.diff(block) != 0)) + 1
        starts = np.concatenate(([0], brk))
        stops = np.concatenate((brk, [m]))
        first = rows[starts]
        span = (rows[stops - 1] - first + 1) * rb
        pos = (first % cap) * rb  # where each run sits in the staging buffer
        stage = np.empty((min(cap, self.shape[0]), *self.row_shape), dtype=self.dtype)
        mv = stage.data.cast("B")
        # Batches: the runs of one block, flushed to ``out`` with one vectorised take.
        run_block = block[starts]
        bounds = np.concatenate(([0], np.flatnonzero(np.diff(run_block)) + 1, [starts.size])).tolist()
        offsets = (self.offset + first * rb).tolist()
        begin_l, end_l = pos.tolist(), (pos + span).tolist()
        starts_l, stops_l = starts.tolist(), stops.tolist()
        fd, preadv = self.fd, os.preadv
        for b0, b1 in zip(bounds[:-1], bounds[1:], strict=True):
            # the hot loop: one system call per run, nothing else (a short read is rare: redo it)
            for p0, p1, off in zip(begin_l[b0:b1], end_l[b0:b1], offsets[b0:b1], strict=True):
                if preadv(fd, [mv[p0:p1]], off) != p1 - p0:
                    self._read_into(mv[p0:p1], off)
            a, z = starts_l[b0], stops_l[b1 - 1]
            picked = stage[rows[a:z] % cap]
            if where is None:
                out[a:z] = picked
            else:
                out[where[a:z]] = picked
        return out


class ArrayRows:
    """The :class:`NpyRows` interface over an array already in memory (e.g. a fresh fit's)."""

    def __init__(self, array: np.ndarray):
        self.array = array
        self.dtype: np.dtype = array.dtype
        self.shape: tuple[int, ...] = array.shape
        self.row_shape = array.shape[1:]

    def read(self, start: int, stop: int) -> np.ndarray:
        if not 0 <= start <= stop <= self.shape[0]:
            raise IndexError(f"rows {start}..{stop} outside 0..{self.shape[0]}")
        return np.array(self.array[start:stop])

    def take(self, rows: np.ndarray, out: np.ndarray | None = None, where: np.ndarray | None = None) -> np.ndarray:
        picked = self.array[np.asarray(rows, dtype=np.int64)]
        if out is None:
            return picked
        out[slice(None) if where is None else where] = picked
        return out


def rows_of(array: np.ndarray) -> NpyRows | ArrayRows:
    """Positioned reads of the file behind a memory-mapped ``.npy`` array (``np.load(...,
    mmap_mode="r")``), so its rows are read without making its pages resident; an array in
    memory is used as it is."""
    if isinstance(array, np.memmap) and array.filename is not None:
        reader = NpyRows(array.filename)
        if reader.shape == array.shape and reader.dtype == array.dtype:
            return reader
        reader.close()  # the file changed under the mapping: read the mapping itself
    return ArrayRows(array)
