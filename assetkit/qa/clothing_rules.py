"""Clothing rules: the map checks (garments) and mesh checks (accessories) of clothing ingest
re-run on the stored copies (:mod:`assetkit.clothing.maps`, :mod:`assetkit.clothing.meshes`)."""

from __future__ import annotations

from collections.abc import Iterator

from ..clothing import paths as clothing_paths
from .context import FileRef, QAContext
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
        todo, out = [], []
        for e in entries:
            bad = sorted(rel for rel in e.files if status[rel] != "ok")
            if bad:
                out.append(
                    self.could_not_check(
                        "stored files are missing or changed (see integrity rules)", e.asset_id, bad[0]
                    )
                )
            else:
                todo.append(e)

        def run(e):
            folder = ctx.library.path(clothing_paths.files_dir(e.data_dir))
            if e.kind == GARMENT:
                return e, check_garment_maps(folder, e.sidecar, e.asset_id).findings
            return e, check_accessory_folder(folder, e.asset_id)[1]

        # Serially: accessory checks load meshes with trimesh or pxr, which are not known to be
        # thread-safe, and 500 small garments take about a second.
        with ctx.progress.task("check clothing", total=len(todo), unit="asset") as task:
            for e, findings in map(run, todo):
                for f in findings:
                    judged = self.judge(
                        f, e.asset_id, f"{clothing_paths.files_dir(e.data_dir)}/{f.file}" if f.file else ""
                    )
                    if judged is not None:
                        out.append(judged)
                task.advance()
        yield from out
