"""The identity domain's declaration: fitted body-shape transfer and face-identity Gaussians.

No catalog layer and no source ingest: fits are made by ``assetkit fit-body`` / ``fit-faces``
and stored in ``data/identity/`` (covered by the library content hash).
"""

from __future__ import annotations

from ..domain import Domain, lazy
from . import paths

DOMAIN = Domain(
    name=paths.NAME,
    prim=None,
    read_catalog=lazy("assetkit.identity.store", "read_catalog"),
    summarise=lazy("assetkit.identity.info", "summarise"),
    qa_rule_modules=("assetkit.qa.identity_rules",),
    default_part="assetkit.default_library.identity",
)
