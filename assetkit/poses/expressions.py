"""Expression sampling, independent of the body pose.

All expression libraries of the catalog are stacked (catalog order) over the union of their
blendshape names (first library's order, then new names as met); a library without a name
contributes 0 for it. Frame ``f`` is drawn with probability proportional to
``activation[f] ** power``, the mean absolute weight over its own library's blendshapes (so
libraries with fewer shapes are not diluted); ``power = 0`` samples frames uniformly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import detmath
from ..errors import BadArgument
from ..library import Library
from .catalog import PoseCatalog, read_catalog


@dataclass
class ExpressionBank:
    """Stacked expression frames. ``weights`` (F,K) float32 over ``names``; ``eye_pose`` (F,6)
    with ``has_eye`` (F,) telling which frames carry one; ``jaw`` (F,3) with ``has_jaw``; ``ids``
    (F,) strings ``<library id>:<frame>``."""

    names: list[str]
    weights: np.ndarray
    eye_pose: np.ndarray
    has_eye: np.ndarray
    jaw: np.ndarray
    has_jaw: np.ndarray
    activation: np.ndarray  # (F,) mean |weight| over the frame's own library's blendshapes
    library_ids: list[str]
    library_of: np.ndarray
    frame_in_library: np.ndarray
    _ids: Any = field(default=None, repr=False, compare=False)  # every row's id, built on first use

    def ids(self, rows: np.ndarray):
        """``<library id>:<frame>`` strings for bank rows, as a pyarrow string array."""
        from ..arrow_arrays import strings, take

        if self._ids is None:  # every row's id once (no pa.array / pc.cast: see arrow_arrays)
            pairs = zip(self.library_of.tolist(), self.frame_in_library.tolist(), strict=True)
            self._ids = strings([f"{self.library_ids[k]}:{f}" for k, f in pairs])
        return take(self._ids, rows)


def load_expression_bank(library: Library, catalog: PoseCatalog | None = None) -> ExpressionBank | None:
    catalog = catalog if catalog is not None else read_catalog(library)
    entries = catalog.sorted_libraries("expressions")
    if not entries:
        return None
    names: list[str] = []
    for e in entries:
        names.extend(n for n in e.names if n not in names)
    col = {n: i for i, n in enumerate(names)}
    parts_w, parts_e, parts_he, parts_j, parts_hj, parts_a, lib_of, frame_in = [], [], [], [], [], [], [], []
    for li, e in enumerate(entries):
        with np.load(library.root / e.data_path, allow_pickle=False) as z:
            w = z["weights"]
            f = w.shape[0]
            full = np.zeros((f, len(names)), dtype=np.float32)
            full[:, [col[n] for n in e.names]] = w
            # Over the library's own names: a 4-shape library is not diluted by a 52-shape one.
            parts_a.append(np.abs(w.astype(np.float64)).mean(axis=1) if w.shape[1] else np.zeros(f))
            parts_w.append(full)
            parts_e.append(z["eye_pose"] if "eye_pose" in z.files else np.zeros((f, 6), np.float32))
            parts_he.append(np.full(f, "eye_pose" in z.files))
            parts_j.append(z["jaw"] if "jaw" in z.files else np.zeros((f, 3), np.float32))
            parts_hj.append(np.full(f, "jaw" in z.files))
        lib_of.append(np.full(f, li, dtype=np.int64))
        frame_in.append(np.arange(f, dtype=np.int64))
    return ExpressionBank(
        names,
        np.concatenate(parts_w),
        np.concatenate(parts_e).astype(np.float32),
        np.concatenate(parts_he),
        np.concatenate(parts_j).astype(np.float32),
        np.concatenate(parts_hj),
        np.concatenate(parts_a),
        [e.library_id for e in entries],
        np.concatenate(lib_of),
        np.concatenate(frame_in),
    )


def expression_probabilities(activation: np.ndarray, power: float = 1.0) -> np.ndarray:
    """(F,) probabilities proportional to ``activation ** power``; ``activation`` (F,) is each
    frame's mean absolute blendshape weight (:attr:`ExpressionBank.activation`). The same bits
    on every CPU (:mod:`assetkit.detmath` for powers other than 0, 1 and 2)."""
    if not np.isfinite(power) or power < 0:
        raise BadArgument(f"--expression-power must be >= 0, got {power}")
    act = np.asarray(activation, dtype=np.float64)
    if power == 0:
        w = np.ones_like(act)
    elif power == 1:
        w = act
    elif power == 2:
        w = act * act
    else:  # a ** p as exp(p log a), 0 at a = 0: numpy's power rounds differently by CPU (detmath)
        w = detmath.exp(power * detmath.log(act))
    total = w.sum()
    if not total > 0:
        raise BadArgument("every expression frame has zero activation; use --expression-power 0 to sample them")
    return w / total
