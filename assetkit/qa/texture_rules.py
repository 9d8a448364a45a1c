"""Texture rules: the map checks of texture ingest (:func:`assetkit.textures.checks.check_texture_set`)
re-run on the stored copies of every catalogued set."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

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

        jobs = [
            (
                {role: ctx.library.root / m.file for role, m in e.maps.items()},
                e.texture_id,
                e.region if e.mask_source == "region" else None,
            )
            for e in todo
        ]
        root = str(ctx.library.root) + os.sep
        with ctx.progress.task("check textures", total=len(todo), unit="set") as task, contextlib.ExitStack() as stack:
            results: Iterator[list[Finding]]
            if ctx.hashes.client is not None:  # decoding on the cluster's workers, masks sent once
                client = ctx.hashes.client
                [shared] = client.scatter([masks], broadcast=True)
                results = (f.result() for f in client.map(_check_set, jobs, masks=shared, pure=False))
            else:
                pool = stack.enter_context(ThreadPoolExecutor(min(4, os.cpu_count() or 1)))
                results = pool.map(lambda j: _check_set(j, masks), jobs)
            for e, findings in zip(todo, results, strict=True):  # input order: the same report
                for f in findings:
                    judged = self.judge(f, e.texture_id, f.file.removeprefix(root))
                    if judged is not None:
                        out.append(judged)
                task.advance()
        yield from out


def _check_set(job: tuple[dict[str, Path], str, str | None], masks: dict[str, np.ndarray | None]) -> list[Finding]:
    """Ingest's checks of one stored set ``(maps by role, texture id, region or None)``; the
    same function on QA's threads and on cluster workers (the report does not depend on
    where it ran)."""
    from ..textures.checks import check_texture_set

    maps, texture_id, region = job
    return check_texture_set(maps, texture_id, region_mask=None if region is None else masks.get(region))
