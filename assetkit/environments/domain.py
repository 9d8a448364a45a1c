"""The environment domain's declaration: equirectangular HDR maps as DomeLights.

An environment source folder is named ``environments`` and holds ``<name>.exr|.hdr`` maps with
optional ``<name>.json`` sidecars (see :mod:`.paths`).
"""

from __future__ import annotations

from ..domain import Domain, lazy
from . import paths

DOMAIN = Domain(
    name=paths.NAME,
    prim=paths.PRIM,
    claims_directory=lazy("assetkit.environments.ingest", "claims_directory"),
    ingest_roots=lazy("assetkit.environments.ingest", "ingest_roots"),
    read_catalog=lazy("assetkit.environments.catalog", "read_catalog"),
    referenced_files=lazy("assetkit.environments.catalog", "referenced_files"),
    summarise=lazy("assetkit.environments.info", "summarise"),
    qa_rule_modules=("assetkit.qa.environment_rules",),
    default_part="assetkit.default_library.environments",
)
