"""Environment rules: the checks of environment ingest re-run on the stored maps
(:mod:`assetkit.environments.latlong`), the catalogued statistics recomputed, and the
sidecar facts sampling and coverage rely on."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..cluster import map_ordered
from .context import QAContext
from .findings import Finding
from .rule import Rule, register

STATS_RTOL = 1e-4  # recomputed statistics agree with the catalogue's to this relative tolerance


@register
class EnvironmentMapsRule(Rule):
    id = "environments.maps"
    description = (
        "stored environment maps pass ingest's checks again (float RGB, 2:1, minimum size, finite and "
        "non-negative texels, not black) and give the catalogued statistics"
    )
    catalog = "environments"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        entries, status = ctx.entries_with_status("environments", lambda e: e.env_id)
        if not entries:
            return
        todo = []
        for e in entries:
            if status.get(e.map_file) != "ok":
                yield self.could_not_check(
                    "stored map is missing or changed (see integrity rules)", e.env_id, e.map_file
                )
            else:
                todo.append(e)
        # decoding every texel again is the heavy part: on the workers when QA has a cluster
        results = map_ordered(
            ctx.hashes.client,
            _remeasure,
            [ctx.library.root / e.map_file for e in todo],
            progress=ctx.progress,
            what="check environments",
            unit="map",
        )
        for e, (stats, problem) in zip(todo, results, strict=True):  # input order: the same report
            if problem is not None:
                yield self.failed(problem, e.env_id, e.map_file)
                continue
            for key in ("mean_luminance", "illuminance_up", "dominant_share"):
                got, want = getattr(stats, key), getattr(e.stats, key)
                if not math.isclose(got, want, rel_tol=STATS_RTOL, abs_tol=1e-9):
                    yield self.failed(
                        f"{key} is {got:.6g} recomputed, {want:.6g} in the catalog", e.env_id, e.map_file, check=key
                    )


def _remeasure(path: Path) -> tuple[Any, str | None]:
    """``(statistics, None)`` of the stored map at ``path`` with ingest's checks of every
    texel passed, or ``(None, what is wrong)``; the same function in-process and on cluster
    workers."""
    from ..environments import latlong
    from ..environments.measure import measure_file
    from ..errors import AssetkitError

    try:
        stats = measure_file(path)[1]
        latlong.check_not_black(stats, path)
    except AssetkitError as exc:
        return None, exc.message
    return stats, None


@register
class EnvironmentMetadataRule(Rule):
    id = "environments.metadata"
    description = "every environment states its licence and whether it is indoor or outdoor (its sidecar)"
    severity = "warning"
    catalog = "environments"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        catalog = ctx.catalog("environments")
        if catalog is None:
            return
        for e in catalog.sorted_entries():
            missing = [k for k, v in (("licence", e.sidecar.licence), ("setting", e.sidecar.setting)) if not v]
            if missing:
                yield self.failed(
                    f"sidecar does not state {' or '.join(missing)}",
                    e.env_id,
                    e.source_file.rsplit(".", 1)[0] + ".json",
                )
