"""Coverage: does the library cover the people and poses it should?

Statistics (:func:`texture_coverage`, :func:`pose_coverage`, :func:`expression_coverage`)
feed both the rules below and the report's charts. Rules:

- ``coverage.monk``: every Monk Skin Tone bucket (1..10) holds a face and a body texture;
- ``coverage.face-match``: every face has a gender-compatible body within the ΔC bound
  (redmean, the sampler's default bound) — else bake-skin has to stretch a distant body;
- ``coverage.gender``: male and female textures are both present and neither is under 30 %;
- ``coverage.poses``: after sampling weights, T-pose frames hold at most 20 % of the mass, and
  some pose class is T-pose-like (else nothing is down-weighted: said as a warning);
- ``coverage.expressions``: an expression library exists;
- ``coverage.environments``: both indoor and outdoor maps, neither under 20 % of those with a
  stated setting, and both directional (sun, lamp) and diffuse lighting;
- ``coverage.hair``: a scalp hair fits male and one fits female identities (and the authored
  hair colours, reported with the statistics).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from ..poses import paths as poses_paths
from .context import QAContext
from .findings import CannotCheck, Finding
from .rule import Rule, register

MONK_BUCKETS = tuple(range(1, 11))
MIN_GENDER_SHARE = 0.3
MAX_TPOSE_SHARE_AFTER = 0.2
MIN_SETTING_SHARE = 0.2
ITA_BINS = np.arange(-90, 91, 10)


@dataclass
class TextureCoverage:
    ids: np.ndarray  # (N,) str
    region: np.ndarray
    gender: np.ndarray
    monk: np.ndarray  # (N,) int 1..10
    ita: np.ndarray  # (N,) degrees
    srgb8: np.ndarray  # (N, 3) sRGB-encoded 0..255 mean skin colour
    unmatched_faces: list[tuple[str, str, float]] = field(default_factory=list)  # (face id, nearest body, ΔC)
    max_delta: float = 0.0

    def monk_counts(self, region: str) -> dict[int, int]:
        sel = self.monk[self.region == region]
        return {b: int((sel == b).sum()) for b in MONK_BUCKETS}

    def gender_counts(self, region: str) -> dict[str, int]:
        sel = self.gender[self.region == region]
        return {g: int((sel == g).sum()) for g in sorted(set(sel.tolist()) | {"male", "female"})}

    def to_dict(self) -> dict:
        out = {
            "max_delta_redmean": self.max_delta,
            "unmatched_faces": [
                {"face": f, "nearest_body": b, "delta": round(d, 3)} for f, b, d in self.unmatched_faces
            ],
        }
        for region in ("face", "body"):
            ita = self.ita[self.region == region]
            out[region] = {
                "textures": int(ita.size),
                "monk": {str(k): v for k, v in self.monk_counts(region).items()},
                "gender": self.gender_counts(region),
                "ita_histogram": {
                    "edges": ITA_BINS.tolist(),
                    "counts": np.histogram(np.clip(ita, -90, 90), ITA_BINS)[0].tolist(),
                },
                "ita_quantiles": (
                    [round(float(q), 3) for q in np.quantile(ita, [0, 0.25, 0.5, 0.75, 1])] if ita.size else []
                ),
            }
        return out


def _require_textures(ctx: QAContext) -> TextureCoverage:
    """:func:`texture_coverage`, or "could not check" when the library has no textures."""
    cov = texture_coverage(ctx)
    if cov is None:
        raise CannotCheck("the library holds no skin textures")
    return cov


def texture_coverage(ctx: QAContext) -> TextureCoverage | None:
    """Tones of every catalogued texture and the faces with no body within the bound; None
    when the library holds no textures."""
    if "texture_coverage" in ctx.memo:
        return ctx.memo["texture_coverage"]
    from ..textures.delta import default_max_delta
    from ..textures.match import distances, gender_compatible

    catalog = ctx.textures
    entries = catalog.sorted_entries() if catalog else []
    if not entries:
        ctx.memo["texture_coverage"] = None
        return None
    cov = TextureCoverage(
        ids=np.array([e.texture_id for e in entries]),
        region=np.array([e.region for e in entries]),
        gender=np.array([e.gender for e in entries]),
        monk=np.array([e.stats.monk for e in entries], np.int64),
        ita=np.array([e.stats.ita_deg for e in entries], np.float64),
        srgb8=np.array([e.stats.srgb8_mean for e in entries], np.float64).reshape(-1, 3),
        max_delta=default_max_delta("redmean"),
    )
    faces, bodies = np.flatnonzero(cov.region == "face"), np.flatnonzero(cov.region == "body")
    if faces.size and bodies.size:
        for a in range(0, faces.size, 1024):  # blocks bound the (faces x bodies) temporaries
            f = faces[a : a + 1024]
            d = distances(cov.srgb8[f], cov.srgb8[bodies], "redmean")
            d = np.where(gender_compatible(cov.gender[f], cov.gender[bodies]), d, np.inf)
            best = d.argmin(1)
            for k, (i, j) in enumerate(zip(f, best, strict=True)):
                dist = float(d[k, j])
                if not dist <= cov.max_delta:
                    cov.unmatched_faces.append(
                        (
                            str(cov.ids[i]),
                            str(cov.ids[bodies[j]]) if np.isfinite(dist) else "",
                            dist if np.isfinite(dist) else -1.0,
                        )
                    )
    elif faces.size:
        cov.unmatched_faces = [(str(cov.ids[i]), "", -1.0) for i in faces]
    ctx.memo["texture_coverage"] = cov
    return cov


@dataclass
class PoseCoverage:
    frames: int
    class_counts: dict[str, int]
    tpose_classes: list[int]
    rest_distance: dict[str, float]  # component -> worst-joint distance of its mean from rest, radians
    tpose_threshold: float
    summary: dict  # WeightSummary.to_dict()
    weight_hist_edges: list[float]
    weight_hist_counts: list[int]
    hands_captured: int
    sequences: int

    def to_dict(self) -> dict:
        return {
            "frames": self.frames,
            "class_counts": self.class_counts,
            "tpose_classes": self.tpose_classes,
            "tpose_rest_distance": {str(k): self.rest_distance[str(k)] for k in self.tpose_classes},
            "tpose_threshold": self.tpose_threshold,
            "nearest_rest_distance": min((d for d in self.rest_distance.values() if d is not None), default=None),
            "weights": {k: round(v, 6) for k, v in self.summary.items()},
            "relative_weight_histogram": {"edges": self.weight_hist_edges, "counts": self.weight_hist_counts},
            "sequences": self.sequences,
            "sequences_with_captured_hands": self.hands_captured,
        }


def pose_coverage(ctx: QAContext) -> PoseCoverage | None:
    """Pose-class histogram, T-pose share and effective sample size before/after the default
    sampling weights; None when the library holds no sequences."""
    if "pose_coverage" in ctx.memo:
        return ctx.memo["pose_coverage"]
    from ..poses.weights import frame_weights

    poses = ctx.poses
    if poses is None or not poses.sequences:
        ctx.memo["pose_coverage"] = None
        return None
    classes = ctx.classes
    if classes is None:
        raise CannotCheck("pose classes are not fitted for the current catalog; run `assetkit classify-poses`")
    p, summary = frame_weights(classes.tpose_prob, classes.interest)
    rel = p * p.size  # 1 = the uniform weight
    edges = [0.0, 0.01, 0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 4.0, 8.0, float("inf")]
    counts = np.histogram(rel, np.array(edges))[0].tolist()
    seqs = poses.sorted_sequences()
    cov = PoseCoverage(
        int(p.size),
        classes.counts(),
        classes.tpose_classes,
        classes.meta["rest_distance"],
        classes.meta["tpose_threshold"],
        summary.to_dict(),
        [e if np.isfinite(e) else 1e9 for e in edges],
        counts,
        sum(1 for e in seqs if e.hands_captured),
        len(seqs),
    )
    ctx.memo["pose_coverage"] = cov
    return cov


ACTIVATION_BINS = 20


def nice_ceiling(x: float) -> float:
    """The smallest m x 10^k, m in 1, 1.25, 1.5, 2, 2.5, 3, 4, 5, 6, 8, at or above ``x`` (1.0 for
    x <= 0 or not finite): a readable axis end."""
    if not (np.isfinite(x) and x > 0):
        return 1.0
    k = np.floor(np.log10(x))
    for m in (1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0):
        if m * 10**k >= x * (1 - 1e-12):
            return float(m * 10**k)
    return float(10 ** (k + 1))


def expression_coverage(ctx: QAContext) -> dict | None:
    """Activation distribution (mean |weight| per frame) of the stacked expression libraries."""
    if "expression_coverage" in ctx.memo:
        return ctx.memo["expression_coverage"]
    from ..poses.expressions import load_expression_bank

    poses = ctx.poses
    bank = load_expression_bank(ctx.library, poses) if poses is not None else None
    if bank is None:
        ctx.memo["expression_coverage"] = None
        return None
    act = bank.activation
    # Bins over the range the activations use (a 0..1 scale put them all in the first bin).
    edges = np.linspace(0.0, nice_ceiling(float(act.max(initial=0))), ACTIVATION_BINS + 1)
    per_shape = np.abs(np.asarray(bank.weights, dtype=np.float64))
    out = {
        "frames": int(act.size),
        "blendshapes": len(bank.names),
        "libraries": bank.library_ids,
        "zero_activation_frames": int((act == 0).sum()),
        "activation_histogram": {
            "edges": [round(float(e), 6) for e in edges],
            "counts": np.histogram(act, edges)[0].tolist(),
        },
        "activation_quantiles": [round(float(q), 6) for q in np.quantile(act, [0, 0.25, 0.5, 0.75, 1])],
        "blendshape_mean_abs": {n: round(float(v), 6) for n, v in zip(bank.names, per_shape.mean(axis=0), strict=True)},
        "blendshape_max_abs": {n: round(float(v), 6) for n, v in zip(bank.names, per_shape.max(axis=0), strict=True)},
    }
    ctx.memo["expression_coverage"] = out
    return out


@register
class MonkRule(Rule):
    id = "coverage.monk"
    description = "each of the 10 Monk Skin Tone buckets holds at least one face and one body texture"
    severity = "warning"
    catalog = "textures"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        cov = _require_textures(ctx)
        for region in ("face", "body"):
            counts = cov.monk_counts(region)
            for b, n in counts.items():
                if n == 0:
                    yield self.failed(f"no {region} texture in Monk bucket {b}", f"{region}/monk-{b:02d}")


@register
class FaceMatchRule(Rule):
    id = "coverage.face-match"
    description = "every face texture has a gender-compatible body texture within the redmean ΔC bound (20)"
    severity = "warning"
    catalog = "textures"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        cov = _require_textures(ctx)
        for face, body, d in cov.unmatched_faces:
            if body:
                yield self.failed(
                    f"no body texture within ΔC {cov.max_delta:g}; nearest compatible is {body} at ΔC {d:.1f}", face
                )
            else:
                yield self.failed("no gender-compatible body texture at all", face)


@register
class GenderRule(Rule):
    id = "coverage.gender"
    description = (
        f"face and body textures include both genders, neither under {MIN_GENDER_SHARE:.0%} of the labelled ones"
    )
    severity = "warning"
    catalog = "textures"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        cov = _require_textures(ctx)
        for region in ("face", "body"):
            if not (cov.region == region).any():
                continue
            g = cov.gender_counts(region)
            labelled = g["male"] + g["female"]
            if labelled == 0:
                yield self.failed(f"no {region} texture carries a gender label", f"{region}/gender")
                continue
            for name in ("male", "female"):
                share = g[name] / labelled
                if share < MIN_GENDER_SHARE:
                    yield self.failed(
                        f"{name} {region} textures are {share:.0%} of the labelled ones "
                        f"({g['male']} male, {g['female']} female)",
                        f"{region}/gender",
                    )


@register
class PoseBalanceRule(Rule):
    id = "coverage.poses"
    description = (
        f"after the default sampling weights T-pose frames hold at most {MAX_TPOSE_SHARE_AFTER:.0%} of the mass, "
        "and some pose class is T-pose-like"
    )
    severity = "warning"
    catalog = "poses"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        cov = pose_coverage(ctx)
        if cov is None:
            return
        s = cov.summary
        if not cov.tpose_classes:
            from ..poses.tpose import describe_tpose

            yield self.failed(describe_tpose(ctx.classes.meta), "pose-classes", poses_paths.CLASSES)
        if s["tpose_share_after"] > MAX_TPOSE_SHARE_AFTER:
            yield self.failed(
                f"T-pose share is {s['tpose_share_after']:.1%} after weighting ({s['tpose_share_before']:.1%} before)",
                "pose-classes",
                poses_paths.CLASSES,
            )


@register
class ExpressionsRule(Rule):
    id = "coverage.expressions"
    description = "an expression library exists, so sampled faces are not all neutral"
    severity = "warning"
    catalog = "poses"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        if ctx.poses is None or not ctx.poses.sequences:
            return
        if expression_coverage(ctx) is None:
            yield self.failed("no expression library; every sampled face will be neutral", "expressions")


def environment_coverage(ctx: QAContext) -> dict | None:
    """Settings, lighting kinds and the spread of brightness of the environment maps (None
    without maps). ``luminance_spread_stops``: log2 of the brightest over the dimmest mean
    luminance (after each map's calibrated exposure)."""
    catalog = ctx.catalog("environments")
    if catalog is None or not catalog.entries:
        return None
    entries = catalog.sorted_entries()
    settings = {
        s: sum((e.setting or "unspecified") == s for e in entries) for s in ("indoor", "outdoor", "unspecified")
    }
    lum = np.array([e.stats.mean_luminance * 2.0**e.sidecar.exposure_ev for e in entries])
    stated = settings["indoor"] + settings["outdoor"]
    return {
        "maps": len(entries),
        "settings": settings,
        "indoor_share": settings["indoor"] / stated if stated else None,
        "lighting": {k: sum(e.stats.lighting == k for e in entries) for k in ("directional", "diffuse")},
        "luminance_spread_stops": float(np.log2(lum.max() / lum.min())) if lum.min() > 0 else None,
        "maps_detail": [
            {
                "env_id": e.env_id,
                "setting": e.setting or "unspecified",
                "lighting": e.stats.lighting,
                "mean_luminance": e.stats.mean_luminance,
                "thumbnail": e.thumbnail,
            }
            for e in entries
        ],
    }


def hair_coverage(ctx: QAContext) -> dict | None:
    """Hair assets per kind and gender fit and their authored colours (None without hair)."""
    catalog = ctx.catalog("hair")
    if catalog is None or not catalog.entries:
        return None
    entries = catalog.sorted_entries()
    return {
        "assets": {k: len(catalog.sorted_entries(k)) for k in ("scalp", "eyebrows", "eyelashes", "beard")},
        "scalp_fits": sorted({e.sidecar.gender_fit for e in catalog.sorted_entries("scalp")}),
        "colours": [{"asset": e.asset_id, "melanin": e.sidecar.melanin, "redness": e.sidecar.redness} for e in entries],
    }


@register
class EnvironmentBalanceRule(Rule):
    id = "coverage.environments"
    description = (
        f"environments include indoor and outdoor maps, neither under {MIN_SETTING_SHARE:.0%} of those with a "
        "stated setting, and both directional and diffuse lighting"
    )
    severity = "warning"
    catalog = "environments"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        cov = environment_coverage(ctx)
        if cov is None:
            return
        share = cov["indoor_share"]
        if share is not None and not MIN_SETTING_SHARE <= share <= 1 - MIN_SETTING_SHARE:
            yield self.failed(f"indoor maps are {share:.0%} of the maps with a stated setting", "settings")
        for kind, count in cov["lighting"].items():
            if not count:
                yield self.failed(f"no {kind} map; every frame will be lit the same way", f"lighting/{kind}")


@register
class HairCoverageRule(Rule):
    id = "coverage.hair"
    description = "a scalp hair fits male identities and one fits female identities"
    severity = "warning"
    catalog = "hair"

    def check(self, ctx: QAContext) -> Iterator[Finding]:
        cov = hair_coverage(ctx)
        if cov is None:
            return
        for gender in ("male", "female"):
            if not set(cov["scalp_fits"]) & {gender, "unisex"}:
                yield self.failed(f"no scalp hair fits {gender} identities", f"scalp/{gender}")


def hair_colour_css(melanin: float, redness: float) -> str:
    """An sRGB swatch for a principled-hair melanin/redness pair, for the report only: eumelanin
    and pheomelanin absorption (d'Eon et al. 2011 coefficients, as Blender's Principled Hair
    BSDF uses) seen through a strand of unit thickness."""
    eu, pheo = melanin * (1 - redness) * 8.0, melanin * redness * 8.0  # amounts; 8 ≈ black hair
    sigma = eu * np.array([0.419, 0.697, 1.37]) + pheo * np.array([0.187, 0.4, 1.05])
    lin = np.exp(-sigma)
    srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    r, g, b = np.clip(np.rint(srgb * 255), 0, 255).astype(int)
    return f"rgb({r},{g},{b})"
