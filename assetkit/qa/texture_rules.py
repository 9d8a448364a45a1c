"""Texture rules: the map checks of texture ingest (:func:`assetkit.textures.checks.check_texture_set`)
re-run on the stored copies of every catalogued set."""

from __future__ import annotations

import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .context import FileRef, QAContext
from .findings import Finding
from .rule import Rule, register


def _region_masks(ctx: QAContext, catalog) -> dict[str, np.ndarray | None]:
    from ..textures import imageio
    from ..textures.mask import mask_from_map

    out: dict[str, np.ndarray | None] = {}
    for region, (file, _) in sorted(catalog.region_masks.items()):
        try:
            _, px = imageio.read_full(ctx.library.root / file, "mask")
            out[region] = mask_from_map(imageio.to_unit_float(px))
        except Exception:  # reported by integrity rules; sets using it are then could-not-check
            out[region] = None
    return out


@register
class TextureMapsRule(Rule):
    id = "textures.maps"
    description = (
        "stored texture maps pass ingest's checks again (readable, channels, resolutions, skin mask, not all black)"
    )
    catalog = "textures"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        from ..textures.catalog import referenced_files
        from ..textures.checks import check_texture_set

        catalog = ctx.textures
        if catalog is None or not catalog.entries:
            return
        entries = catalog.sorted_entries()
        refs = [FileRef("textures", *ref) for ref in referenced_files(ctx.library, catalog)]
        status = ctx.file_status(refs)
        masks = _region_masks(ctx, catalog)
        todo, out = [], []
        for e in entries:
            bad = [m.file for m in e.maps.values() if status[m.file] != "ok"]
            if bad:
                out.append(
                    self.could_not_check(
                        "stored maps are missing or changed (see integrity rules)", e.texture_id, bad[0]
                    )
                )
            elif e.mask_source == "region" and masks.get(e.region) is None:
                out.append(self.could_not_check(f"the {e.region} region mask is missing or unreadable", e.texture_id))
            else:
                todo.append(e)

        def run(e):
            maps = {role: ctx.library.root / m.file for role, m in e.maps.items()}
            region = masks.get(e.region) if e.mask_source == "region" else None
            return e, check_texture_set(maps, e.texture_id, region_mask=region)

        root = str(ctx.library.root) + os.sep
        with (
            ctx.progress.task("check textures", total=len(todo), unit="set") as task,
            ThreadPoolExecutor(min(4, os.cpu_count() or 1)) as pool,
        ):
            for e, findings in pool.map(run, todo):
                for f in findings:
                    judged = self.judge(f, e.texture_id, f.file.removeprefix(root))
                    if judged is not None:
                        out.append(judged)
                task.advance()
        yield from out
