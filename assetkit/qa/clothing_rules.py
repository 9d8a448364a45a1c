"""Clothing rules: the map checks (garments) and mesh checks (accessories) of clothing ingest
re-run on the stored copies (:mod:`assetkit.clothing.maps`, :mod:`assetkit.clothing.meshes`); an
asset whose stored files, sidecar and check parameters are unchanged takes its findings from the
check cache (:mod:`assetkit.qa.checkcache`)."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from functools import partial

from ..clothing import paths as clothing_paths
from .checkcache import check_identity, findings_from_json, findings_to_json
from .context import FileRef, QAContext, walk_files
from .findings import Finding
from .rule import Rule, register


@register
class ClothingChecksRule(Rule):
    id = "clothing.checks"
    description = "stored garment maps and accessory meshes pass ingest's checks again (ids as in clothing ingest)"
    catalog = "clothing"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        from ..clothing.catalog import referenced_files
        from ..clothing.categories import GARMENT
        from ..clothing.maps import check_garment_maps
        from ..clothing.meshes import check_accessory_folder

        catalog = ctx.clothing
        if catalog is None or not catalog.entries:
            return
        entries = catalog.sorted_entries()
        refs = [FileRef("clothing", *ref) for ref in referenced_files(ctx.library, catalog)]
        status = ctx.file_status(refs)
        out, checkable = [], []
        for e in entries:
            bad = sorted(rel for rel in e.files if status[rel] != "ok")
            if bad:
                out.append(
                    self.could_not_check(
                        "stored files are missing or changed (see integrity rules)", e.asset_id, bad[0]
                    )
                )
            else:
                checkable.append(e)
        todo, hits = ctx.checks.partition(CHECK, checkable, check_params, lambda e: _inputs(ctx, e), findings_from_json)
        for e, cached in hits:
            out += self.judge_all(cached, e.asset_id, partial(_in_folder, e))

        def run(item):
            e, key = item
            folder = ctx.library.path(clothing_paths.files_dir(e.data_dir))
            if e.kind == GARMENT:
                return e, key, check_garment_maps(folder, e.sidecar, e.asset_id).findings
            return e, key, check_accessory_folder(folder, e.asset_id)[1]

        # Serially: accessory checks load meshes with trimesh or pxr, which are not known to be
        # thread-safe, and 500 small garments take about a second.
        with ctx.progress.task("check clothing", total=len(todo), unit="asset") as task:
            for e, key, findings in map(run, todo):
                ctx.checks.store(CHECK, key, findings_to_json(findings))
                out += self.judge_all(findings, e.asset_id, partial(_in_folder, e))
                task.advance()
        yield from out


def _in_folder(e, f: Finding) -> str:
    """The file of finding ``f`` of asset ``e`` (relative to its stored folder) relative to the
    library root."""
    return f"{clothing_paths.files_dir(e.data_dir)}/{f.file}" if f.file else ""


CHECK = "clothing.checks"  # the name of this check's results in the check cache (and its version)


def check_params() -> dict:
    """The thresholds of clothing ingest's map and mesh checks (the constants of the modules
    that implement them), those modules' sources and the decoders' versions: part of each
    cached result's key."""
    from .. import usd
    from ..clothing import coverage, findings, maps, meshes, sidecar

    modules = [coverage, maps, meshes]
    return check_identity(modules, [*modules, findings, sidecar, usd, sys.modules[__name__]], DECODERS)


DECODERS = ("OpenImageIO", "numpy", "pymeshlab", "usd-core")  # maps, meshes, USD meshes


def _inputs(ctx: QAContext, e) -> dict:
    """What the check of asset ``e`` reads: its sidecar and every file of its stored folder (the
    checks look files up by name there, so an added file changes the key too)."""
    rels = sorted(walk_files(ctx.library.root, clothing_paths.files_dir(e.data_dir)))
    digests = ctx.hashes.hashes(rels)
    return {
        "asset_id": e.asset_id,
        "sidecar": e.sidecar.to_dict(),
        "files": [[rel, digests[rel]] for rel in rels],
    }
