"""Per-frame sampling weights ``w = c * m**p``.

``c = 1 - q * (1 - tpose_weight)`` with ``q`` the frame's T-pose probability (summed
responsibility of the T-pose components, :mod:`.classify`): ``tpose_weight`` for a certain
T-pose, 1 for a frame that is surely not one, in proportion between. ``m`` is the mean joint
rotation angle over body joints 1..21 (radians, each in [0, pi]); ``p`` is ``interest_power``. With
``balance="dataset"`` each dataset's weights are rescaled to the same total, so one huge
subset does not dominate.

The weights of a whole library are computed **in blocks** (:func:`sampling_cdf`): the only
per-frame array held is the float64 CDF the draws search (8 bytes a frame); a drawn frame's
probability is recomputed from its own ``(q, m, dataset)`` with the library-wide constants of a
:class:`WeightModel` — the same operations on the same values, so the same bits as a whole-array
computation. Sums over all frames are numpy's pairwise sums, taken leaf by leaf in numpy's own
split order (:func:`pairwise_sums`), so blocking changes no bit either; and no sum goes through
BLAS, whose threaded dot product rounds differently with the number of threads. The logarithms
and exponentials are :mod:`assetkit.detmath`'s, not numpy's, whose float64 loops round
differently on CPUs with and without AVX-512: the same bits whichever loops numpy picks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import detmath
from ..errors import BadArgument

BALANCE_METHODS = ("none", "dataset")
BLOCK = 1 << 16  # frames per block of the weight passes
# Up to this --tpose-weight, c * m (c <= the weight, m <= pi) cannot overflow: p = 1 takes one log.
ONE_LOG_MAX_WEIGHT = 1e300

# A column reader: ``read(start, stop)`` gives frames ``[start, stop)``'s values (m,) of one
# per-frame column (T-pose probability, interest, dataset code). Each pass of the weights reads
# only the columns it uses.
Rows = Callable[[int, int], np.ndarray]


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


def pairwise_sums(n: int, leaf: Callable[[int, int], list[float]], block: int | None = None) -> list[float]:
    """numpy's pairwise sums of several length-``n`` sequences, computed a leaf at a time.

    ``leaf(start, stop)`` returns ``np.add.reduce`` of each sequence's values ``[start, stop)``
    (``stop - start <= block``, default :data:`BLOCK`); leaves are visited in order, left to right. numpy sums a
    contiguous float64 array by halving it (the first half rounded down to a multiple of 8)
    down to blocks of 128; splitting the same way down to ``block`` and letting numpy sum each
    leaf gives exactly ``np.sum`` of the whole array, without holding it.
    """

    size = max(BLOCK if block is None else block, 128)  # numpy sums 128 values or fewer directly

    def rec(lo: int, hi: int) -> list[float]:
        if hi - lo <= size:
            return leaf(lo, hi)
        half = (hi - lo) // 2
        half -= half % 8
        left, right = rec(lo, lo + half), rec(lo + half, hi)
        return [a + b for a, b in zip(left, right, strict=True)]

    return rec(0, n)


def effective_sample_size(w: np.ndarray) -> float:
    """Kish's effective sample size of weights ``w`` (n,) (pairwise sums, no BLAS)."""
    w = np.asarray(w, dtype=np.float64)
    s2 = float(np.sum(w * w))
    return float(w.sum() ** 2 / s2) if s2 > 0 else 0.0


def _check(tpose_weight: float, interest_power: float, balance: str) -> None:
    if not (np.isfinite(tpose_weight) and tpose_weight >= 0):
        raise BadArgument(f"--tpose-weight must be >= 0, got {tpose_weight}")
    if not np.isfinite(interest_power):
        raise BadArgument(f"--interest-power must be finite, got {interest_power}")
    if balance not in BALANCE_METHODS:
        raise BadArgument(f"--balance must be one of {', '.join(BALANCE_METHODS)}, got {balance!r}")


def _log_weights(tpose_prob, interest, tpose_weight: float, interest_power: float) -> tuple[np.ndarray, np.ndarray]:
    """(q, log w) (m,) float64 of frames with T-pose probability and interest (m,)."""
    q = np.clip(np.asarray(tpose_prob, dtype=np.float64), 0.0, 1.0)
    m = np.asarray(interest, dtype=np.float64)
    # In log space, shifted by the maximum: m**p over- or underflows for large |p| (m**3000),
    # while the normalised weights stay well defined.
    c = 1.0 - q * (1.0 - tpose_weight)
    if interest_power == 0:  # p = 0 ignores interest
        return q, detmath.log(c)
    if interest_power == 1 and tpose_weight <= ONE_LOG_MAX_WEIGHT:
        # the default: one logarithm, of c * m (0, so -inf, at rest). Chosen by the parameters
        # alone, never by the values, so a frame's weight has the same bits alone or in a block.
        with np.errstate(invalid="ignore"):  # c = 0 with m = inf: NaN, weight 0 as below
            return q, detmath.log(c * m)
    # a frame exactly at rest (m = 0) has no interest for any p != 0, also p < 0
    logw = detmath.log(c)
    logw += np.where(m > 0, interest_power * detmath.log(np.where(m > 0, m, 1.0)), -np.inf)
    return q, logw


def _shifted_exp(logw: np.ndarray, shift: float) -> np.ndarray:
    finite = np.isfinite(logw)
    w = np.zeros_like(logw)
    w[finite] = detmath.exp(logw[finite] - shift)
    return w


@dataclass(frozen=True)
class WeightModel:
    """The library-wide constants of the weights: ``p = exp(log w - shift) * scale[dataset] / total``.

    ``shift`` the largest finite log weight; ``scale`` (D,) float64 per-dataset factors
    (``balance="dataset"``) or None; ``total`` the sum of the scaled weights."""

    tpose_weight: float
    interest_power: float
    shift: float
    scale: np.ndarray | None
    total: float

    def probabilities(self, tpose_prob, interest, dataset_codes=None) -> np.ndarray:
        """Sampling probabilities (m,) float64 of any m frames, bit for bit what the whole
        library's computation gives them (elementwise operations on the frames' own values)."""
        _, logw = _log_weights(tpose_prob, interest, self.tpose_weight, self.interest_power)
        w = _shifted_exp(logw, self.shift)
        if self.scale is not None:
            w = w * self.scale[np.asarray(dataset_codes)]
        return w / self.total


def _weights_in_place(
    buf: np.ndarray,
    tpose_prob: Rows,
    interest: Rows,
    dataset_codes: Rows | None,
    *,
    tpose_weight: float,
    interest_power: float,
    balance: str,
    datasets: int,
) -> tuple[WeightModel, WeightSummary]:
    """Fill ``buf`` (N,) float64 with the normalised probabilities, one block at a time.

    The passes (each over all frames in blocks), with the columns each reads: log weights and
    their maximum (``tpose_prob``, ``interest``); shifted weights and, balanced, each dataset's
    total, accumulated in frame order as ``bincount`` does (``dataset_codes``); balanced, the
    scaled weights (``dataset_codes``); probabilities with the summary's sums (``tpose_prob``)."""
    n = buf.size
    spans = [(lo, min(lo + BLOCK, n)) for lo in range(0, n, BLOCK)]
    codes = dataset_codes if balance == "dataset" else None
    if balance == "dataset" and codes is None:
        raise BadArgument("balance='dataset' needs the dataset of every frame")

    shift = -np.inf
    for lo, hi in spans:
        _, logw = _log_weights(tpose_prob(lo, hi), interest(lo, hi), tpose_weight, interest_power)
        buf[lo:hi] = logw
        finite = logw[np.isfinite(logw)]
        if finite.size:
            shift = max(shift, float(finite.max()))
    if not np.isfinite(shift):
        raise BadArgument("every frame has zero weight (all frames T-pose with --tpose-weight 0, or no motion)")
    totals = np.zeros(datasets)
    for lo, hi in spans:
        buf[lo:hi] = _shifted_exp(buf[lo:hi], shift)
        if codes is not None:
            np.add.at(totals, codes(lo, hi), buf[lo:hi])  # sequential per dataset, as bincount
    scale = None
    if codes is not None:
        present = totals > 0
        scale = np.zeros_like(totals)
        scale[present] = 1.0 / totals[present]
        for lo, hi in spans:
            buf[lo:hi] = buf[lo:hi] * scale[codes(lo, hi)]
    total = float(np.sum(buf))  # the whole array at hand: numpy's own pairwise sum
    if not total > 0:
        raise BadArgument("every frame has zero weight (all frames T-pose with --tpose-weight 0, or no motion)")

    def leaf(lo: int, hi: int) -> list[float]:
        q = np.clip(np.asarray(tpose_prob(lo, hi), dtype=np.float64), 0.0, 1.0)
        p = buf[lo:hi] / total
        buf[lo:hi] = p
        return [float(np.add.reduce(q)), float(np.add.reduce(p * p)), float(np.add.reduce(p * q))]

    sum_q, sum_p2, sum_pq = pairwise_sums(n, leaf)
    sum_p = float(np.sum(buf))
    summary = WeightSummary(
        ess_before=float(n),
        ess_after=float(sum_p**2 / sum_p2) if sum_p2 > 0 else 0.0,
        tpose_share_before=sum_q / n,
        tpose_share_after=sum_pq,
    )
    return WeightModel(float(tpose_weight), float(interest_power), shift, scale, total), summary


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
    _check(tpose_weight, interest_power, balance)
    codes = None
    if balance == "dataset":
        if dataset_of_frame is None:
            raise BadArgument("balance='dataset' needs the dataset of every frame")
        codes = np.asarray(dataset_of_frame)
    q_all, m_all = np.asarray(tpose_prob), np.asarray(interest)

    def slices(a: np.ndarray | None) -> Rows | None:
        return None if a is None else lambda lo, hi: a[lo:hi]

    p = np.empty(q_all.shape[0])
    _, summary = _weights_in_place(
        p,
        lambda lo, hi: q_all[lo:hi],
        lambda lo, hi: m_all[lo:hi],
        slices(codes),
        tpose_weight=tpose_weight,
        interest_power=interest_power,
        balance=balance,
        datasets=int(codes.max(initial=-1)) + 1 if codes is not None else 0,
    )
    return p, summary


def sampling_cdf(
    n: int,
    tpose_prob: Rows,
    interest: Rows,
    dataset_codes: Rows | None = None,
    *,
    tpose_weight: float = 0.05,
    interest_power: float = 1.0,
    balance: str = "none",
    datasets: int = 0,
) -> tuple[WeightModel, np.ndarray, WeightSummary]:
    """The weights of ``n`` frames whose columns the readers give, as ``(model, cdf, summary)``.

    ``cdf`` (n,) float64 is ``cumsum(p) / cumsum(p)[-1]`` (what draws search, ``side="right"``),
    built in place: the one per-frame array held. ``model.probabilities`` gives any frame's
    ``p``. ``dataset_codes`` and ``datasets`` (the number of codes): for ``balance="dataset"``."""
    _check(tpose_weight, interest_power, balance)
    cdf = np.empty(n)
    model, summary = _weights_in_place(
        cdf,
        tpose_prob,
        interest,
        dataset_codes,
        tpose_weight=tpose_weight,
        interest_power=interest_power,
        balance=balance,
        datasets=datasets,
    )
    carry = 0.0
    for lo in range(0, n, BLOCK):  # cumsum block by block, each continuing the last: np.cumsum's bits
        blk = cdf[lo : lo + BLOCK]
        blk[0] += carry
        np.cumsum(blk, out=blk)
        carry = float(blk[-1])
    cdf /= cdf[-1]
    return model, cdf, summary
