"""On-disk layout of the environment domain (a leaf module).

Sources: ``<root>/environments/<name>.<ext>`` (``.exr`` or ``.hdr``) with an optional sidecar
``<name>.json`` beside the map. In a library: ``catalogs/environments.usda`` and one
never-modified version folder per stored map, ``data/environments/<name>/<hash12>/`` holding
the copied map (same file name) and ``thumbnail.png`` (tone-mapped, 128 x 64 sRGB).
"""

from __future__ import annotations

from pathlib import Path

NAME = "environments"
PRIM = "Environments"  # /Library/Environments in catalogs/environments.usda
LAYER = f"catalogs/{NAME}.usda"
DATA = f"data/{NAME}"
SOURCE_FOLDER = "environments"  # the folder name a source root holds its maps in
HDR_SUFFIXES = (".exr", ".hdr")  # floating-point formats assetkit ingests
LDR_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff")  # read only to reject them with a reason
SIDECAR_SUFFIX = ".json"
THUMBNAIL = "thumbnail.png"


def version_dir(name: str, source_sha256: str) -> str:
    """``data/environments/<name>/<hash12>`` (relative to the library root) of one stored map."""
    return f"{DATA}/{name}/{source_sha256.split(':', 1)[-1][:12]}"


def is_map_file(path: Path) -> bool:
    """Is ``path``'s suffix one an environment folder's map may have (HDR, or LDR to reject)?"""
    return path.suffix.lower() in HDR_SUFFIXES + LDR_SUFFIXES
