"""``assetkit info`` summary of the environment catalog."""

from __future__ import annotations

from collections import Counter

from ..library import Library
from .catalog import read_catalog


def summarise(library: Library) -> dict:
    """Map count, per setting (indoor / outdoor / unspecified) and lighting kind (directional /
    diffuse), and the range of mean luminance and up-facing illuminance."""
    entries = read_catalog(library).sorted_entries()
    lum = [e.stats.mean_luminance for e in entries]
    ill = [e.stats.illuminance_up for e in entries]
    return {
        "maps": len(entries),
        "settings": dict(sorted(Counter(e.setting or "unspecified" for e in entries).items())),
        "lighting": dict(sorted(Counter(e.stats.lighting for e in entries).items())),
        "mean_luminance_range": [float(f"{min(lum):.4g}"), float(f"{max(lum):.4g}")] if lum else [],
        "illuminance_up_range": [float(f"{min(ill):.4g}"), float(f"{max(ill):.4g}")] if ill else [],
    }
