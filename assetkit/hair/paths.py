"""On-disk layout of the hair domain (a leaf module).

Sources: ``<root>/hair/<kind>/<name>/hair.usd|hair.usda|hair.usdc`` plus ``asset.json``
(:mod:`.sidecar`). In a library: ``catalogs/hair.usda`` and one never-modified version folder
per stored asset, ``data/hair/<kind>/<name>/<hash12>/`` holding ``files/`` (the copied source
files) and ``payload.usdc`` (the curves re-authored in the head joint's frame, see
:mod:`.curves`).
"""

from __future__ import annotations

NAME = "hair"
PRIM = "Hair"  # /Library/Hair in catalogs/hair.usda
LAYER = f"catalogs/{NAME}.usda"
DATA = f"data/{NAME}"
SOURCE_FOLDER = "hair"
KINDS = ("scalp", "eyebrows", "eyelashes", "beard")
CURVES_NAMES = ("hair.usd", "hair.usda", "hair.usdc")
SIDECAR_NAME = "asset.json"
PAYLOAD = "payload.usdc"
PARENT_JOINT = "head"


def version_dir(asset_id: str, source_sha256: str) -> str:
    """An asset's version folder ``data/hair/<kind>/<name>/<sha12>`` (never modified)."""
    return f"{DATA}/{asset_id}/{source_sha256.split(':', 1)[-1][:12]}"
