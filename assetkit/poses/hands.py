"""MANO hand splicing for frames whose sequence has no captured hands.

Hand poses are 45 axis-angle values (15 joints, MANO order, radians) relative to the flat
hand, as in AMASS. Left hands are drawn from the ``L`` libraries and right hands from the
``R`` libraries, independently; when only one side exists, its poses are mirrored
(:func:`~assetkit.poses.mirror.mirror_hand`) for the other. Sources are recorded as
``captured`` or ``mano:<side of the library>:<row in that side's libraries, concatenated in
catalog order>``: a right hand whose source says ``mano:L:17`` is the mirror of left pose 17.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..library import Library
from .catalog import PoseCatalog, read_catalog
from .mirror import mirror_hand


@dataclass
class HandBank:
    """All hand poses of one side's libraries: ``poses`` (N,45) float32, ``side`` of origin."""

    poses: np.ndarray
    origin: str  # "L" or "R": which side's libraries the poses came from
    mirrored: bool  # True if these are the other side's poses, mirrored


def load_hand_banks(library: Library, catalog: PoseCatalog | None = None) -> tuple[HandBank | None, HandBank | None]:
    """(left bank, right bank); (None, None) when the library has no hand library."""
    catalog = catalog if catalog is not None else read_catalog(library)
    sides: dict[str, list[np.ndarray]] = {"L": [], "R": []}
    for entry in catalog.sorted_libraries("hands"):
        sides[entry.side].append(np.load(library.root / entry.data_path, allow_pickle=False, mmap_mode=None))
    banks = {s: np.concatenate(v).astype(np.float32) for s, v in sides.items() if v}
    if not banks:
        return None, None
    left = HandBank(banks["L"], "L", False) if "L" in banks else HandBank(mirror_hand(banks["R"]), "R", True)
    right = HandBank(banks["R"], "R", False) if "R" in banks else HandBank(mirror_hand(banks["L"]), "L", True)
    return left, right


def splice_hands(
    hand: np.ndarray, replace: np.ndarray, bank: HandBank, u: np.ndarray, *, in_place: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Replace rows of ``hand`` (n,45) where ``replace`` (n,) with the bank rows that the
    uniforms ``u`` (n,) in [0, 1) pick (row ``floor(u * N)``, uniform over the bank).

    Returns (new hands (n,45), bank row per sample (n,) int64, -1 where the hand was kept);
    ``in_place`` writes into ``hand`` itself (e.g. a view of a sampler's own pose rows).
    """
    size = bank.poses.shape[0]
    draw = np.minimum((np.asarray(u) * size).astype(np.int64), size - 1)
    out = hand if in_place else hand.copy()
    out[replace] = bank.poses[draw[replace]]
    return out, np.where(replace, draw, -1)
