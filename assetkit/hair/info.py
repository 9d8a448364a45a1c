"""``assetkit info`` summary of the hair catalog."""

from __future__ import annotations

from collections import Counter

from ..library import Library
from .catalog import read_catalog
from .paths import KINDS


def summarise(library: Library) -> dict:
    """Assets per kind and per gender fit, curves in total, and the authored colour range."""
    entries = read_catalog(library).sorted_entries()
    per = Counter(e.kind for e in entries)
    mel = [e.sidecar.melanin for e in entries]
    return {
        "assets": len(entries),
        "curves": sum(int(e.stats["curves"]) for e in entries),
        "kinds": {k: per[k] for k in KINDS if per[k]},
        "gender_fit": dict(sorted(Counter(e.sidecar.gender_fit for e in entries).items())),
        "melanin_range": [min(mel), max(mel)] if mel else [],
    }
