"""The environment domain's declaration (see :mod:`assetkit.domain`)."""

from __future__ import annotations

from ..domain import Domain
from .paths import DOMAIN as NAME
from .paths import PRIM


def _claims(path):
    from .ingest import claims_directory

    return claims_directory(path)


def _ingest(library, roots, options, progress):
    from .ingest import ingest_roots

    return ingest_roots(library, roots, options, progress)


def _read(library):
    from .catalog import read_catalog

    return read_catalog(library)


def _summarise(library):
    from .info import summarise

    return summarise(library)


DOMAIN = Domain(
    name=NAME,
    prim=PRIM,
    claims_directory=_claims,
    ingest_roots=_ingest,
    read_catalog=_read,
    summarise=_summarise,
    qa_rule_modules=("assetkit.qa.environment_rules",),
    default_part="assetkit.default_library.environments",
)
