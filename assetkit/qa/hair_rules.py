"""Hair rules: the curve checks of hair ingest (:func:`assetkit.hair.curves.read_curves`)
re-run on the stored source files, and the payload's curve count against the catalog."""

from __future__ import annotations

from collections.abc import Iterator

from .context import QAContext
from .findings import Finding
from .rule import Rule, register


@register
class HairCurvesRule(Rule):
    id = "hair.curves"
    description = (
        "stored hair files pass ingest's checks again (BasisCurves present, vertex counts consistent, widths, "
        "no NaN, metres, inside the head region) and the payload holds the catalogued curves"
    )
    catalog = "hair"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        from ..errors import AssetkitError
        from ..hair.curves import read_curves
        from ..hair.paths import CURVES_NAMES

        entries, status = ctx.entries_with_status("hair", lambda e: e.asset_id)
        if not entries:
            return
        for e in entries:
            bad = sorted(f for f in e.files if status[f] != "ok")
            if bad:
                yield self.could_not_check(
                    "stored files are missing or changed (see integrity rules)", e.asset_id, bad[0]
                )
                continue
            source = next(f for f in sorted(e.files) if f.rsplit("/", 1)[-1] in CURVES_NAMES)
            try:
                src = read_curves(ctx.library.root / source)
                payload = read_curves(ctx.library.root / e.payload)
            except AssetkitError as exc:
                yield self.failed(exc.message, e.asset_id, source)
                continue
            if payload.curves != src.curves or payload.curves != e.stats["curves"]:
                yield self.failed(
                    f"payload holds {payload.curves} curves, the source {src.curves}, the catalog {e.stats['curves']}",
                    e.asset_id,
                    e.payload,
                )


@register
class HairKindsRule(Rule):
    id = "hair.kinds"
    description = "the library holds eyebrows and eyelashes (every identity gets both)"
    severity = "warning"
    catalog = "hair"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        catalog = ctx.catalog("hair")
        if catalog is None or not catalog.entries:
            return
        for kind in ("eyebrows", "eyelashes"):
            if not catalog.sorted_entries(kind):
                yield self.failed(f"no {kind} asset; identities will be sampled without {kind}", kind)
