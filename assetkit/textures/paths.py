"""Where the texture domain keeps things in a library (paths relative to the library root, POSIX).

The one definition of the texture domain's on-disk layout, used by ingest, the index and QA.
A leaf module.
"""

from __future__ import annotations

NAME = "textures"
PRIM = "Textures"  # /Library/Textures in catalogs/textures.usda
LAYER = f"catalogs/{NAME}.usda"
DATA = f"data/{NAME}"
MASKS = f"{DATA}/masks"  # region masks, <region>-<sha12><suffix>


def stored_map(region: str, name: str, role: str, sha256: str, suffix: str) -> str:
    """A stored map: ``data/textures/<region>/<name>/<role>-<sha12><suffix>`` (content-named)."""
    return f"{DATA}/{region}/{name}/{role}-{_short(sha256, 12)}{suffix}"


def region_mask(region: str, sha256: str, suffix: str) -> str:
    return f"{MASKS}/{region}-{_short(sha256, 12)}{suffix}"


def stats_table(rows_sha256: str) -> str:
    """The texture stats table, named by the sha256 of its rows (immutable)."""
    return f"{DATA}/stats-{_short(rows_sha256, 16)}.parquet"


def _short(sha256: str, n: int) -> str:
    return sha256.split(":", 1)[-1][:n]
