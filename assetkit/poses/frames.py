"""The live frames of a pose library in one global order, read from the frame store.

Global frame ``i`` runs over the catalogued sequences sorted by sequence id, each sequence's
stored frames in order. Derived per-frame data (pose classes, interest) is aligned to this
order, and samplers address frames by it. Nothing here loads the whole store: columns are
read in place (memory-mapped for passes over all frames, positioned reads for chosen rows) and
rows are gathered segment by segment.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..errors import EmptyLibrary
from ..library import Library
from .catalog import PoseCatalog, SequenceEntry, read_catalog
from .paths import store_dir
from .store import COLUMNS, FrameStore, check_holds


@dataclass
class GatherPlan:
    """Where the rows of ``size`` global frames live: ``seq`` (size,) int64 sequence of each
    frame; ``parts`` one ``(segment index, positions (m,) int64 into the output, store rows
    (m,) int64)`` per segment holding any of them, rows ascending."""

    size: int
    seq: np.ndarray
    parts: list[tuple[int, np.ndarray, np.ndarray]]


@dataclass
class FrameIndex:
    """Sequences in global order with their frame offsets and store locations.

    ``offsets`` (S+1,) int64: sequence ``s`` owns global frames ``offsets[s]:offsets[s+1]``;
    ``segment_of`` (S,) int32 index into ``segments``; ``start`` (S,) int64 first store row.
    """

    library: Library
    sequences: list[SequenceEntry]
    offsets: np.ndarray
    segments: list[str]
    segment_of: np.ndarray
    start: np.ndarray
    store: FrameStore

    @classmethod
    def open(cls, library: Library, catalog: PoseCatalog | None = None) -> FrameIndex:
        catalog = catalog if catalog is not None else read_catalog(library)
        seqs = catalog.sorted_sequences()
        if not seqs:
            raise EmptyLibrary(
                "the library holds no pose sequences; run `assetkit ingest` on mocap files first", path=library.root
            )
        counts = np.array([e.store.count for e in seqs], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(counts)])
        segments = sorted({e.store.segment for e in seqs})
        seg_pos = {name: i for i, name in enumerate(segments)}
        store = FrameStore(store_dir(library))
        # Open every column now: a later ingest may delete segments this catalog state refers to,
        # and an open mapping or descriptor survives the unlink, while a lazy open would find them gone.
        for name in segments:
            segment = store.segment(name)
            for column in COLUMNS:
                segment.column(column)
                segment.reader(column)
        for e in seqs:  # sampling refuses a catalog whose rows another sequence wrote
            check_holds(store.segment(e.store.segment), e.sequence_id, e.store)
        return cls(
            library,
            seqs,
            offsets,
            segments,
            np.array([seg_pos[e.store.segment] for e in seqs], dtype=np.int32),
            np.array([e.store.start for e in seqs], dtype=np.int64),
            store,
        )

    @property
    def n_frames(self) -> int:
        return int(self.offsets[-1])

    def sequence_of(self, frames: np.ndarray) -> np.ndarray:
        """Sequence index (into ``sequences``) of each global frame index, (n,) int64."""
        return np.searchsorted(self.offsets, frames, side="right") - 1

    def plan(self, frames: np.ndarray) -> GatherPlan:
        """The store rows of global frames ``frames`` (n,), grouped by segment and sorted, so
        several columns are gathered for the same frames without recomputing the mapping."""
        frames = np.asarray(frames, dtype=np.int64)
        seq = self.sequence_of(frames)
        rows = self.start[seq] + (frames - self.offsets[seq])
        segs = self.segment_of[seq]
        parts = []
        for k in range(len(self.segments)):
            sel = np.flatnonzero(segs == k)
            if sel.size:
                sel = sel[np.argsort(rows[sel], kind="stable")]  # sorted reads are page-cache friendly
                parts.append((k, sel, rows[sel]))
        return GatherPlan(frames.size, seq, parts)

    def gather(self, column: str, frames: np.ndarray, plan: GatherPlan | None = None) -> np.ndarray:
        """Rows of a store column for global frame indices ``frames`` (n,), in that order
        (``plan``: :meth:`plan` of the same ``frames``, to share the mapping across columns)."""
        if plan is None:
            plan = self.plan(frames)
        first = self.store.segment(self.segments[0]).reader(column)
        out = np.empty((plan.size, *first.row_shape), dtype=first.dtype)
        for k, sel, rows in plan.parts:
            # positioned reads, not the mapping: a random gather would make every page it
            # touches (and its fault-around neighbours) resident in this process
            self.store.segment(self.segments[k]).reader(column).take(rows, out, where=sel)
        return out

    def iter_column(self, column: str, chunk: int = 1 << 17) -> Iterator[tuple[int, np.ndarray]]:
        """``(first global frame, rows)`` over all live frames in global order, ``chunk`` at a time."""
        buf: list[np.ndarray] = []
        size = 0
        first = 0
        for s, e in enumerate(self.sequences):
            arr = self.store.read_range(e.store, column)
            if s % 64 == 0:
                self.store.segment(e.store.segment).release()
            pos = 0
            while pos < arr.shape[0]:
                take = min(chunk - size, arr.shape[0] - pos)
                buf.append(arr[pos : pos + take])
                size += take
                pos += take
                if size == chunk:
                    yield first, np.concatenate(buf)
                    first += size
                    buf, size = [], 0
        if size:
            yield first, np.concatenate(buf)
