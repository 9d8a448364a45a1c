"""Face -> body texture matching on catalogued skin-tone statistics (no image decoding).

Gender coherence: a face and a body are *compatible* unless both carry a gender label
(male / female) and the labels differ; ``neutral`` and unlabelled textures match all. Since
the colour adjustment corrects the tone but not anatomy baked into a texture, gender comes
first: filtered sampling picks uniformly among compatible bodies within the bound; when none
is within it, it takes the nearest compatible body and flags the row (``within_bound`` false).
Only when the library has no compatible body at all is gender ignored (``gender_match`` false).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import BadArgument
from .delta import METRICS, default_max_delta, metric_column, redmean_delta_sq_pairwise, validate_metric
from .index import TextureIndex

LABELLED = ("male", "female")
CHUNK_ROWS = 1024  # faces per distance block: 1024 x 1000 bodies x 4 B = 4 MB per temporary (cache-sized)


def gender_codes(gender: np.ndarray) -> np.ndarray:
    """int8 codes: 1 male, 2 female, 0 anything else (neutral, unknown) — compatible with all."""
    g = np.asarray(gender).astype(str)
    return ((g == "male") * 1 + (g == "female") * 2).astype(np.int8)


def gender_compatible(face_gender: np.ndarray, body_gender: np.ndarray) -> np.ndarray:
    """(n, m) bool: face ``i`` may take body ``j`` (labels differ only if one is unlabelled/neutral)."""
    return compatible_codes(gender_codes(face_gender), gender_codes(body_gender))


def compatible_codes(face_codes: np.ndarray, body_codes: np.ndarray) -> np.ndarray:
    """:func:`gender_compatible` on :func:`gender_codes` (cheap on large blocks)."""
    f = face_codes[:, None]
    b = body_codes[None, :]
    return (f == b) | (f == 0) | (b == 0)


def search_distances(
    face_values: np.ndarray, body_values: np.ndarray, metric: str
) -> tuple[np.ndarray, Callable[[float], float]]:
    """(n, m) values ordered like the metric's differences, and the map of a bound onto them
    (redmean: squared ΔC in float32, bound squared; ciede2000: ΔE00 itself)."""
    if metric == "redmean":
        return redmean_delta_sq_pairwise(face_values, body_values), lambda d: d * d
    return distances(face_values, body_values, metric), lambda d: d


def distances(
    face_values: np.ndarray, body_values: np.ndarray, metric: str = "redmean", dtype=np.float64
) -> np.ndarray:
    """(n, m) colour differences between faces (n, 3) and bodies (m, 3) in ``metric``'s space."""
    fn = METRICS[validate_metric(metric)][1]
    f = np.asarray(face_values, dtype=dtype)
    b = np.asarray(body_values, dtype=dtype)
    return fn(f[:, None, :], b[None, :, :])


def check_max_delta(max_delta: float | None, metric: str) -> float:
    """The bound to use: ``max_delta`` if finite and >= 0, else the metric's default if None."""
    if max_delta is None:
        return default_max_delta(metric)
    if not np.isfinite(max_delta) or max_delta < 0:
        raise BadArgument(f"--max-delta must be a finite number >= 0, got {max_delta!r}")
    return float(max_delta)


def filtered_choice(
    dist: np.ndarray, allowed: np.ndarray, max_delta: float, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pick one body per face row.

    ``dist`` (n, m) differences, ``allowed`` (n, m) gender compatibility, ``u`` (n,) uniform
    [0, 1) draws. Returns ``(choice (n,) int, within_bound (n,) bool, gender_match (n,) bool)``.
    Uniform among allowed bodies within ``max_delta``; else the nearest allowed; rows with no
    allowed body at all use every body.
    """
    any_allowed: np.ndarray = np.asarray(allowed.any(axis=1))
    if not any_allowed.all():
        allowed = allowed | ~any_allowed[:, None]
    cand = dist <= max_delta
    cand &= allowed
    k = np.count_nonzero(cand, axis=1)
    within = k > 0
    target = np.minimum((u * k).astype(np.int64), np.maximum(k - 1, 0))
    # The target-th candidate: first column where the running candidate count exceeds target.
    count_type = np.int16 if cand.shape[1] < 2**15 else np.int32
    choice = np.argmax(np.cumsum(cand, axis=1, dtype=count_type) > target[:, None].astype(count_type), axis=1)
    out = np.flatnonzero(~within)
    if out.size:  # rows with no candidate take the nearest allowed body
        choice[out] = np.argmin(np.where(allowed[out], dist[out], np.inf), axis=1)
    return choice, within, any_allowed


@dataclass(frozen=True)
class BodyMatch:
    body_texture: str
    delta: float
    gender: str
    gender_compatible: bool
    monk: int


@dataclass(frozen=True)
class MatchResult:
    """Bodies within ``max_delta`` of a face, nearest first, and the nearest one overall."""

    face_texture: str
    face_gender: str
    face_monk: int
    metric: str
    max_delta: float
    matches: list[BodyMatch]
    nearest: BodyMatch | None

    def to_dict(self) -> dict:
        return asdict(self)


def match_skin(
    index: TextureIndex, face_id: str, max_delta: float | None = None, metric: str = "redmean"
) -> MatchResult:
    """Body textures within ``max_delta`` of face ``face_id``'s tone, nearest first (ties by id)."""
    validate_metric(metric)
    max_delta = check_max_delta(max_delta, metric)
    if not face_id.startswith("face/"):
        face_id = f"face/{face_id}" if "/" not in face_id else face_id
    fi = index.row_of(face_id)
    if index.region[fi] != "face":
        raise BadArgument(f"{face_id!r} is a {index.region[fi]} texture; match-skin takes a face texture id")
    bodies = index.rows("body")
    col = metric_column(metric)
    values = getattr(index, col)
    d = distances(values[[fi]], values[bodies], metric)[0]
    compat = gender_compatible(index.gender[[fi]], index.gender[bodies])[0]
    order = np.lexsort((index.ids[bodies], d))
    rows = [
        BodyMatch(
            str(index.ids[bodies[j]]),
            float(d[j]),
            str(index.gender[bodies[j]]),
            bool(compat[j]),
            int(index.monk[bodies[j]]),
        )
        for j in order
    ]
    within = [r for r in rows if r.delta <= max_delta]
    return MatchResult(
        face_id, str(index.gender[fi]), int(index.monk[fi]), metric, max_delta, within, rows[0] if rows else None
    )
