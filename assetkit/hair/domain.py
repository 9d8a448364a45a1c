"""The hair domain's declaration: BasisCurves strand assets parented to the head.

A hair root is a folder named ``hair`` holding ``<kind>/<name>/`` asset folders (see
:mod:`.paths`).
"""

from __future__ import annotations

from ..domain import Domain, lazy
from . import paths

DOMAIN = Domain(
    name=paths.NAME,
    prim=paths.PRIM,
    claims_directory=lazy("assetkit.hair.ingest", "claims_directory"),
    ingest_roots=lazy("assetkit.hair.ingest", "ingest_roots"),
    read_catalog=lazy("assetkit.hair.catalog", "read_catalog"),
    referenced_files=lazy("assetkit.hair.catalog", "referenced_files"),
    summarise=lazy("assetkit.hair.info", "summarise"),
    qa_rule_modules=("assetkit.qa.hair_rules",),
    default_part="assetkit.default_library.hair",
)
