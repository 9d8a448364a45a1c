"""Re-check what the clothing catalog holds, for QA: stored files against their recorded
sha256, then the same map or mesh checks ingest ran, on the stored copies."""

from __future__ import annotations

from pathlib import Path

from ..hashing import sha256_file
from ..library import Library
from .catalog import ClothingEntry, read_catalog
from .categories import GARMENT
from .findings import Finding
from .maps import check_garment_maps
from .meshes import check_accessory_folder


def verify_files(library: Library, entry: ClothingEntry) -> list[Finding]:
    """An error per stored file that is missing or whose sha256 differs from the catalog's."""
    out = []
    for rel, sha in sorted(entry.files.items()):
        path = library.root / rel
        if not path.is_file():
            out.append(Finding("error", "files.present", "catalogued file is missing", entry.asset_id, rel))
            continue
        found = sha256_file(path)
        if found != sha:
            out.append(
                Finding(
                    "error",
                    "files.sha256",
                    f"content changed since ingest: expected {sha}, found {found}",
                    entry.asset_id,
                    rel,
                )
            )
    return out


def verify_entry(library: Library, entry: ClothingEntry) -> list[Finding]:
    """File hashes, then the ingest checks re-run on ``<data_dir>/files`` (skipped when files
    are missing or changed, which already makes the entry fail)."""
    findings = verify_files(library, entry)
    if findings:
        return findings
    folder = library.root / entry.data_dir / "files"
    if entry.kind == GARMENT:
        return check_garment_maps(folder, entry.sidecar, entry.asset_id).findings
    return check_accessory_folder(Path(folder), entry.asset_id)[1]


def verify_library(library: Library) -> dict[str, list[Finding]]:
    """``{asset id: findings}`` for every catalogued clothing asset."""
    return {e.asset_id: verify_entry(library, e) for e in read_catalog(library).sorted_entries()}
