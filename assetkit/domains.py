"""The registry: every domain assetkit knows, in ingest/QA/``info`` order.

Adding a domain is adding its declaration here (see ``docs/architecture.md``); nothing else
keeps a list of domains. Imports only the declarations, which import their implementations
lazily, so this module is cheap to import.
"""

from __future__ import annotations

from .clothing.domain import DOMAIN as CLOTHING
from .domain import Domain
from .environments.domain import DOMAIN as ENVIRONMENTS
from .errors import BadArgument
from .hair.domain import DOMAIN as HAIR
from .identity.domain import DOMAIN as IDENTITY
from .poses.domain import DOMAIN as POSES
from .textures.domain import DOMAIN as TEXTURES

# Hair before clothing: both hold <folder>/<name>/asset.json, and a hair root must be claimed as hair.
DOMAINS: tuple[Domain, ...] = (POSES, IDENTITY, TEXTURES, HAIR, CLOTHING, ENVIRONMENTS)


def get(name: str) -> Domain:
    """The domain called ``name``; :class:`~assetkit.errors.BadArgument` naming the known ones."""
    for d in DOMAINS:
        if d.name == name:
            return d
    raise BadArgument(f"unknown domain {name!r}; assetkit knows {', '.join(names())}")


def names() -> tuple[str, ...]:
    return tuple(d.name for d in DOMAINS)


def with_catalog() -> tuple[Domain, ...]:
    """Domains with a catalog layer (``catalogs/<name>.usda``), in registry order."""
    return tuple(d for d in DOMAINS if d.prim is not None)
