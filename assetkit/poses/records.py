"""What the pose readers return: one validated record per source file.

A leaf of the poses package (imports nothing from assetkit), so the readers
(:mod:`assetkit.poses.readers`, :mod:`assetkit.poses.arkit`) and their users (ingest, identity
fits) share the types without importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

POSE_WIDTH = 162  # 54 joints x 3 (layout.py); repeated here so this module stays a leaf


@dataclass
class Motion:
    """A validated mocap sequence in the 54-joint layout, at its source frame rate.

    ``blocks``: the pose as ``(first layout column, (F, w) float64 array)`` pieces, usually views
    of the source file's arrays; layout columns no block covers are zero (SMPL+H has no eyes).
    :attr:`pose` assembles them into (F,162) float64 axis-angle radians (layout.py order);
    ingest never does: it takes the stored rows only (:meth:`pose_rows`). ``jaw`` (F,3);
    ``trans`` (F,3) metres; ``betas`` (B,); ``gender`` None when the file has none.
    """

    kind: str
    surface_model: str
    fps: float | None
    blocks: tuple[tuple[int, np.ndarray], ...]
    jaw: np.ndarray
    trans: np.ndarray
    betas: np.ndarray
    gender: str | None
    fps_source: str = "file"  # "file" | "flag"

    @property
    def frames(self) -> int:
        return int(self.trans.shape[0])

    @cached_property
    def pose(self) -> np.ndarray:
        """(F,162) float64: every source frame in the layout (built on first use)."""
        return self.pose_rows(slice(None), np.float64)

    def pose_rows(self, rows: np.ndarray | slice, dtype: type = np.float32) -> np.ndarray:
        """(M,162) ``dtype``: the layout rows of source frames ``rows``, taken from the blocks
        without building the whole float64 pose (cast once, on assignment: the same values as
        ``pose[rows].astype(dtype)``). A slice (:func:`even_slice` of evenly spaced rows: a 60
        or 120 fps source stored at 30) is read through a strided view, without a gathered
        float64 copy."""
        n = len(range(self.frames)[rows]) if isinstance(rows, slice) else int(np.asarray(rows).shape[0])
        out: np.ndarray = np.empty((n, POSE_WIDTH), dtype=dtype)
        covered = np.zeros(POSE_WIDTH, dtype=bool)
        for first, block in self.blocks:
            out[:, first : first + block.shape[1]] = block[rows]
            covered[first : first + block.shape[1]] = True
        if not covered.all():
            out[:, ~covered] = 0  # layout columns no block covers (SMPL+H has no eyes)
        return out

    @cached_property
    def column_ranges(self) -> tuple[np.ndarray, np.ndarray]:
        """``(min, max)`` (162,) float64 of every layout column over all frames (0 for columns
        no block covers); NaN where a column holds NaN. One pass over the source arrays serves
        the value checks and the hands-captured test."""
        lo = np.zeros(POSE_WIDTH)
        hi = np.zeros(POSE_WIDTH)
        for first, block in self.blocks:
            lo[first : first + block.shape[1]] = block.min(axis=0)
            hi[first : first + block.shape[1]] = block.max(axis=0)
        return lo, hi


@dataclass
class SubjectShape:
    """A subject shape file (``shape.npz`` / ``*_stagei.npz``): gender and betas."""

    kind: str
    gender: str | None
    betas: np.ndarray


@dataclass
class HandLibrary:
    """A MANO hand pose library: ``poses`` (N,45) axis-angle radians, 15 joints in MANO order."""

    side: str  # "L" | "R"
    poses: np.ndarray
    kind: str = "mano-hands"


@dataclass
class ExpressionLibrary:
    """Expression frames: ``weights`` (F,K) blendshape activations, optional ``eye_pose`` (F,6,
    left then right eye axis-angle, radians) and ``jaw`` (F,3)."""

    weights: np.ndarray
    names: list[str]
    eye_pose: np.ndarray | None = None
    jaw: np.ndarray | None = None
    kind: str = "expressions"
    extra: dict = field(default_factory=dict)


Record = Motion | SubjectShape | HandLibrary | ExpressionLibrary


def even_slice(rows: np.ndarray, n: int) -> slice | np.ndarray:
    """``rows`` (M,) int as the equivalent slice of an axis of length ``n`` when they are
    evenly spaced, ascending and within ``[0, n)``; else ``rows`` itself. Indexing with the
    slice gives a view where the index array gives a copy."""
    if rows.ndim != 1 or rows.size == 0 or rows[0] < 0 or rows[-1] >= n:
        return rows
    if rows.size == 1:
        return slice(int(rows[0]), int(rows[0]) + 1)
    step = int(rows[1] - rows[0])
    if step <= 0 or not bool((np.diff(rows) == step).all()):
        return rows
    return slice(int(rows[0]), int(rows[-1]) + 1, step)
