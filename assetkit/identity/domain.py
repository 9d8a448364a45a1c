"""The identity domain's declaration: fitted body-shape transfer and face-identity Gaussians.

No catalog layer and no source ingest: fits are made by ``assetkit fit-body`` / ``fit-faces``
and stored in ``data/identity/`` (covered by the library content hash).
"""

from __future__ import annotations

from ..domain import Domain
from . import paths


def _summarise(library) -> dict:
    from .info import summarise

    return summarise(library)


def _read_catalog(library) -> dict:
    """The identity "catalog": its stored fits, ``{"body": Stored | None, "face": Stored | None}``."""
    from .store import load_body_fit, load_face_fit

    return {
        "body": load_body_fit(library) if library.path(paths.BODY_FIT).is_file() else None,
        "face": load_face_fit(library) if library.path(paths.FACE_FIT).is_file() else None,
    }


def _qa_rule_modules():
    from ..qa import identity_rules

    return (identity_rules,)


def _default_part():
    from ..default_library import identity

    return identity


DOMAIN = Domain(
    name=paths.NAME,
    prim=None,
    read_catalog=_read_catalog,
    summarise=_summarise,
    qa_rule_modules=_qa_rule_modules,
    default_part=_default_part,
)
