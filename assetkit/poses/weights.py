"""Per-frame sampling weights ``w = c * m**p``.

``c = 1 - q * (1 - tpose_weight)`` with ``q`` the frame's T-pose probability (summed
responsibility of the T-pose components, :mod:`.classify`): ``tpose_weight`` for a certain
T-pose, 1 for a frame that is surely not one, in proportion between. ``m`` is the mean joint
rotation angle over body joints 1..21 (radians, each in [0, pi]); ``p`` is ``interest_power``. With
``balance="dataset"`` each dataset's weights are rescaled to the same total, so one huge
subset does not dominate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import BadArgument

BALANCE_METHODS = ("none", "dataset")


@dataclass
class WeightSummary:
    """Effective sample size ``(sum w)^2 / sum w^2`` and T-pose share (the expected share of
    T-pose frames, ``mean(q)`` uniformly and ``sum(p * q)`` after weighting)."""

    ess_before: float
    ess_after: float
    tpose_share_before: float
    tpose_share_after: float

    def to_dict(self) -> dict:
        return {k: float(v) for k, v in self.__dict__.items()}


def effective_sample_size(w: np.ndarray) -> float:
    """Kish's effective sample size of weights ``w`` (n,)."""
    w = np.asarray(w, dtype=np.float64)
    s2 = float(np.dot(w, w))
    return float(w.sum() ** 2 / s2) if s2 > 0 else 0.0


def frame_weights(
    tpose_prob: np.ndarray,
    interest: np.ndarray,
    dataset_of_frame: np.ndarray | None = None,
    *,
    tpose_weight: float = 0.05,
    interest_power: float = 1.0,
    balance: str = "none",
) -> tuple[np.ndarray, WeightSummary]:
    """Normalised sampling probabilities (n,) float64 summing to 1, and their summary.

    ``tpose_prob`` (n,) T-pose probability in [0, 1] (a bool mask is 0 or 1); ``interest`` (n,)
    mean joint angle in radians; ``dataset_of_frame``
    (n,) int dataset codes (needed for ``balance="dataset"``).
    """
    if not (np.isfinite(tpose_weight) and tpose_weight >= 0):
        raise BadArgument(f"--tpose-weight must be >= 0, got {tpose_weight}")
    if not np.isfinite(interest_power):
        raise BadArgument(f"--interest-power must be finite, got {interest_power}")
    if balance not in BALANCE_METHODS:
        raise BadArgument(f"--balance must be one of {', '.join(BALANCE_METHODS)}, got {balance!r}")
    q = np.clip(np.asarray(tpose_prob, dtype=np.float64), 0.0, 1.0)
    m = np.asarray(interest, dtype=np.float64)
    # In log space, shifted by the maximum: m**p over- or underflows for large |p| (m**3000),
    # while the normalised weights stay well defined.
    c = 1.0 - q * (1.0 - tpose_weight)
    with np.errstate(divide="ignore"):
        logw = np.log(c)
        if interest_power != 0:  # p = 0 ignores interest; a frame exactly at rest (m = 0) has none for p != 0
            logw = logw + np.where(m > 0, interest_power * np.log(np.where(m > 0, m, 1.0)), -np.inf)
    finite = np.isfinite(logw)
    w = np.zeros_like(m)
    if finite.any():
        w[finite] = np.exp(logw[finite] - logw[finite].max())
    if balance == "dataset":
        if dataset_of_frame is None:
            raise BadArgument("balance='dataset' needs the dataset of every frame")
        codes = np.asarray(dataset_of_frame)
        totals = np.bincount(codes, weights=w)
        present = totals > 0
        scale = np.zeros_like(totals)
        scale[present] = 1.0 / totals[present]
        w = w * scale[codes]
    total = w.sum()
    if not total > 0:
        raise BadArgument("every frame has zero weight (all frames T-pose with --tpose-weight 0, or no motion)")
    p = w / total
    summary = WeightSummary(
        ess_before=float(q.size),
        ess_after=effective_sample_size(p),
        tpose_share_before=float(q.mean()),
        tpose_share_after=float(np.sum(p * q)),  # numpy's pairwise sum: no BLAS threads
    )
    return p, summary
