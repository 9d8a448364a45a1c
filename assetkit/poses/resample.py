"""Resampling a sequence to a target frame rate by nearest source frame.

A fixed integer stride (``floor(src/30)``) turns 50 or 59.94 fps captures into the wrong
rate (stride 1 or 1 keeps 50/59.94 fps); picking the source frame nearest each target time
keeps the duration right for any pair of rates and is exact for integer ratios.
"""

from __future__ import annotations

import numpy as np

from ..errors import BadFrameRate, EmptySequence

_EPS = 1e-7  # absorbs float error in k*src/dst so integer ratios land on exact frames


def resample_indices(n_source: int, source_fps: float, target_fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Source frame index and time (s) of every target frame.

    ``n_source`` frames at ``source_fps`` span ``(n_source-1)/source_fps`` seconds; target
    frame ``k`` sits at ``k/target_fps`` for every such time within that span, and takes the
    source frame nearest to it (ties go to the later frame). Returns ``(indices int64 (M,),
    times float64 (M,))``; indices are non-decreasing and within ``[0, n_source)``.
    """
    if n_source <= 0:
        raise EmptySequence("sequence has no frames")
    if not (np.isfinite(source_fps) and source_fps > 0 and np.isfinite(target_fps) and target_fps > 0):
        raise BadFrameRate(f"frame rates must be positive and finite (source {source_fps}, target {target_fps})")
    m = resampled_frames(n_source, source_fps, target_fps)
    k = np.arange(m, dtype=np.float64)
    idx = np.floor(k * source_fps / target_fps + 0.5 + _EPS).astype(np.int64)
    np.minimum(idx, n_source - 1, out=idx)
    return idx, k / target_fps


def resampled_frames(n_source: int, source_fps: float, target_fps: float) -> int:
    """How many frames :func:`resample_indices` returns, computed without allocating (ingest
    compares it with ``--max-frames`` first)."""
    return int(np.floor((n_source - 1) * target_fps / source_fps + _EPS)) + 1
