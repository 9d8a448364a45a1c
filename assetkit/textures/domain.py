"""The texture domain's declaration: skin texture sets (face/body maps) with skin-tone statistics.

A texture root is a folder with ``face/`` and/or ``body/`` holding one folder per set.
"""

from __future__ import annotations

from pathlib import Path

from ..domain import Domain
from . import paths


def _claims_directory(path: Path) -> bool:
    from .layout import is_texture_root  # not .ingest: ingest asks every domain about every folder

    return is_texture_root(Path(path))


def _ingest(library, roots, options, progress):
    from .ingest import ingest_roots

    return ingest_roots(library, roots, options, progress)


def _read_catalog(library):
    from .catalog import read_catalog

    return read_catalog(library)


def _referenced_files(library, catalog):
    from .catalog import referenced_files

    return referenced_files(library, catalog)


def _summarise(library) -> dict:
    from .info import summarise

    return summarise(library)


def _qa_rule_modules():
    from ..qa import texture_rules

    return (texture_rules,)


def _default_part():
    from ..default_library import textures

    return textures


DOMAIN = Domain(
    name=paths.NAME,
    prim=paths.PRIM,
    claims_directory=_claims_directory,
    ingest_roots=_ingest,
    ingest_flags=(("face_mask", "--face-mask"), ("body_mask", "--body-mask")),
    inputs="texture roots (<root>/face, <root>/body)",
    read_catalog=_read_catalog,
    referenced_files=_referenced_files,
    summarise=_summarise,
    qa_rule_modules=_qa_rule_modules,
    default_part=_default_part,
)
