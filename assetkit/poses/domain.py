"""The pose domain's declaration: mocap sequences, hand-pose and expression libraries.

Its files are recognised one by one by content (npz, npy, pickle, Live Link Face CSV) among
everything a directory-claiming domain does not take.
"""

from __future__ import annotations

from pathlib import Path

from ..domain import Domain
from . import paths


def _recognises_file(path: Path) -> bool:
    from .readers import looks_like_pose_file

    return looks_like_pose_file(path)


def _ingest(library, files, options, progress):
    from .ingest import ingest_pose_files

    return ingest_pose_files(library, files, options, progress)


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
    from ..qa import pose_rules

    return (pose_rules,)


def _default_part():
    from ..default_library import poses

    return poses


DOMAIN = Domain(
    name=paths.NAME,
    prim=paths.PRIM,
    recognises_file=_recognises_file,
    file_suffixes=paths.SOURCE_SUFFIXES,
    ingest_roots=_ingest,
    read_catalog=_read_catalog,
    referenced_files=_referenced_files,
    summarise=_summarise,
    qa_rule_modules=_qa_rule_modules,
    default_part=_default_part,
)
