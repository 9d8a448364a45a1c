"""The clothing domain's declaration: garments (maps + coverage) and mesh accessories.

A clothing root is a folder of ``<category>/<name>/asset.json`` asset folders (or one such folder).
"""

from __future__ import annotations

from ..domain import Domain, lazy
from . import paths

DOMAIN = Domain(
    name=paths.NAME,
    prim=paths.PRIM,
    claims_directory=lazy("assetkit.clothing.ingest", "claims_directory"),
    ingest_roots=lazy("assetkit.clothing.ingest", "ingest_roots"),
    read_catalog=lazy("assetkit.clothing.catalog", "read_catalog"),
    referenced_files=lazy("assetkit.clothing.catalog", "referenced_files"),
    summarise=lazy("assetkit.clothing.info", "summarise"),
    qa_rule_modules=("assetkit.qa.clothing_rules",),
    default_part="assetkit.default_library.clothing",
)
