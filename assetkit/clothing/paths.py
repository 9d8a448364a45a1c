"""Where the clothing domain keeps things in a library (paths relative to the library root, POSIX).

The one definition of the clothing domain's on-disk layout, used by ingest, the catalog and QA.
A leaf module.
"""

from __future__ import annotations

NAME = "clothing"
PRIM = "Clothing"  # /Library/Clothing in catalogs/clothing.usda
LAYER = f"catalogs/{NAME}.usda"
DATA = f"data/{NAME}"
FILES = "files"  # inside a version folder: the copied source files and derived ones


def version_dir(asset_id: str, source_sha256: str) -> str:
    """An asset's version folder ``data/clothing/<category>/<name>/<sha12>`` (never modified)."""
    return f"{DATA}/{asset_id}/{source_sha256.split(':', 1)[-1][:12]}"


def files_dir(version: str) -> str:
    """The stored files of a version folder (``<version>/files``)."""
    return f"{version}/{FILES}"
