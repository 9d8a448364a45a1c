"""The pose domain's declaration: mocap sequences, hand-pose and expression libraries.

Its files are recognised one by one by content (npz, npy, pickle, Live Link Face CSV) among
everything a directory-claiming domain does not take.
"""

from __future__ import annotations

from ..domain import Domain, lazy
from . import paths

DOMAIN = Domain(
    name=paths.NAME,
    prim=paths.PRIM,
    recognises_file=lazy("assetkit.poses.readers", "looks_like_pose_file"),
    file_suffixes=paths.SOURCE_SUFFIXES,
    ingest_roots=lazy("assetkit.poses.ingest", "ingest_pose_files"),
    read_catalog=lazy("assetkit.poses.catalog", "read_catalog"),
    referenced_files=lazy("assetkit.poses.catalog", "referenced_files"),
    summarise=lazy("assetkit.poses.info", "summarise"),
    qa_rule_modules=("assetkit.qa.pose_rules",),
    default_part="assetkit.default_library.poses",
)
