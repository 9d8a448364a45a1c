"""UV coverage of a garment: which texels of the body's UV space it occupies.

Masks are kept in image orientation (row 0 = top of the image = v = 1, column 0 = u = 0) and
downsampled to ``COVERAGE_SIZE`` x ``COVERAGE_SIZE`` cells holding the covered fraction of
each cell as uint8 (0 = bare, 255 = fully covered). Two garments *overlap* where both cover
at least half of a cell; overlapping garments with the same ``layer`` are a layering
conflict (neither is drawn over the other).
"""

from __future__ import annotations

import numpy as np

COVERAGE_SIZE = 64
COVERED_AT = 128  # a cell counts as covered from half its texels (uint8 fraction >= 128)
CONFLICT_MIN_CELLS = 4  # ~0.1 % of UV space; fewer shared cells is seam bleed, not a conflict
FLOAT_TOLERANCE = 1e-3  # half-float spacing at 0.5 is 4.9e-4; anything finer is noise


def displacement_tolerance(bits: int | None) -> float:
    """How far from the midlevel a displacement value must be to count as "displaced"
    (normalised units): 1.5 code values for integer maps (a midlevel of 0.5 is not
    representable in 8 or 16 bits), :data:`FLOAT_TOLERANCE` for float maps (``bits`` None)."""
    if bits is None:
        return FLOAT_TOLERANCE
    return 1.5 / float((1 << bits) - 1)


def coverage_texels(
    displacement: np.ndarray, midlevel: float, tolerance: float, opacity: np.ndarray | None = None
) -> np.ndarray:
    """Covered texels, bool (H,W): displacement (H,W), normalised units, differs from
    ``midlevel`` by more than ``tolerance``, or ``opacity`` (H,W) in [0,1] is above zero."""
    mask = np.abs(displacement.astype(np.float64) - midlevel) > tolerance
    if opacity is not None:
        mask |= opacity > 0.5 / 255.0
    return mask


def downsample(mask: np.ndarray, size: int = COVERAGE_SIZE) -> np.ndarray:
    """Covered fraction per cell of a ``size`` x ``size`` grid, uint8 (size,size), from a
    bool mask (H,W) with H, W >= size (each texel goes to the cell its centre falls in)."""
    h, w = mask.shape
    if h < size or w < size:
        raise ValueError(f"mask {w}x{h} is smaller than the {size}x{size} coverage grid")
    rows = (np.arange(h) * size) // h
    cols = (np.arange(w) * size) // w
    cell = (rows[:, None] * size + cols[None, :]).ravel()
    covered = np.bincount(cell, weights=mask.ravel().astype(np.float64), minlength=size * size)
    total = np.bincount(cell, minlength=size * size)
    return np.rint(255.0 * covered / total).astype(np.uint8).reshape(size, size)


def covered_cells(fractions: np.ndarray) -> np.ndarray:
    """Bool of the same shape: cells covered at least half."""
    return fractions >= COVERED_AT


def overlap_counts(fractions: np.ndarray) -> np.ndarray:
    """Shared covered cells between every pair, int64 (N,N), from fractions uint8 (N,S,S)."""
    cells = covered_cells(fractions).reshape(fractions.shape[0], -1).astype(np.float32)
    # A matrix product counts shared cells for all pairs at once (exact: counts < 2**24).
    return np.rint(cells @ cells.T).astype(np.int64)


def conflict_matrix(fractions: np.ndarray, layers: np.ndarray) -> np.ndarray:
    """Layering conflicts, bool (N,N) symmetric with a False diagonal: the pair shares at least
    :data:`CONFLICT_MIN_CELLS` covered cells and has the same ``layers`` (N,) draw order."""
    n = fractions.shape[0]
    if n == 0:
        return np.zeros((0, 0), dtype=bool)
    layers = np.asarray(layers)
    conflict = (overlap_counts(fractions) >= CONFLICT_MIN_CELLS) & (layers[:, None] == layers[None, :])
    np.fill_diagonal(conflict, False)
    return conflict
