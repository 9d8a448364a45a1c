"""The texture domain's declaration: skin texture sets (face/body maps) with skin-tone statistics.

A texture root is a folder with ``face/`` and/or ``body/`` holding one folder per set.
"""

from __future__ import annotations

from ..domain import Domain, lazy
from . import paths

DOMAIN = Domain(
    name=paths.NAME,
    prim=paths.PRIM,
    # .layout, not .ingest: ingest asks every domain about every folder
    claims_directory=lazy("assetkit.textures.layout", "is_texture_root"),
    ingest_roots=lazy("assetkit.textures.ingest", "ingest_roots"),
    ingest_flags=(("face_mask", "--face-mask"), ("body_mask", "--body-mask")),
    inputs="texture roots (<root>/face, <root>/body)",
    read_catalog=lazy("assetkit.textures.catalog", "read_catalog"),
    referenced_files=lazy("assetkit.textures.catalog", "referenced_files"),
    summarise=lazy("assetkit.textures.info", "summarise"),
    qa_rule_modules=("assetkit.qa.texture_rules",),
    default_part="assetkit.default_library.textures",
)
