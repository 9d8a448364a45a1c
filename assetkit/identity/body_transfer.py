"""Gendered → neutral body shape transfer by linear least squares.

Flatten vertices to 3V rows. For each gender g, with neutral template ``T_n`` (3V,) and basis
``S_n`` (3V, K_n), solve in the least-squares sense

    T_g − T_n ≈ S_n · o_g          (o_g: (K_n,), the template offset in neutral betas)
    S_g[:, i] ≈ S_n · M_g[i, :]    for every gendered basis vector i  (M_g: (K_g, K_n))

so a gendered shape ``β_g`` (K_g,) maps to ``β_n = o_g + β_g · M_g`` (row vectors), the
neutral shape whose rest-pose mesh is closest (in summed squared vertex distance) to the
gendered one. What the neutral basis cannot express is the *residual*; it is reported, not
hidden: per-gender template/basis residuals and, for random ``β_g ~ N(0, I)``, the RMS and max
vertex distance (mm) between ``SMPL_g(β_g)`` and ``SMPL_n(β_n)`` in the rest pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import BadArgument, BadShape, InsufficientData, NonFiniteValues
from .smplh_model import ShapeModel, check_same_vertices

GENDERED = ("male", "female")
ERROR_SAMPLES = 1000  # random β_g for the transfer-error report
ERROR_SEED = 0
_CHUNK = 64  # samples per block in the error report: 64 × 3V float64 stays ~10 MB for V = 6890


@dataclass(frozen=True)
class GenderTransfer:
    """The fit for one gender.

    ``offset`` o_g (K_n,) and ``matrix`` M_g (K_g, K_n), both in units of neutral betas.
    ``residuals``: ``template_rms_mm`` / ``template_max_mm`` (per-vertex distance of what
    ``S_n · o_g`` misses of ``T_g − T_n``), ``template_relative`` (‖residual‖ / ‖T_g − T_n‖),
    ``basis_relative`` (K_g,) list (‖S_g[:, i] − S_n M_g[i]‖ / ‖S_g[:, i]‖).
    ``transfer_error``: ``rms_mm``, ``max_mm`` over ``samples`` random shapes and all vertices.
    """

    gender: str
    offset: np.ndarray
    matrix: np.ndarray
    residuals: dict
    transfer_error: dict


@dataclass(frozen=True)
class BodyTransferFit:
    """Both genders' transfer into one neutral model's beta space (K_n betas)."""

    neutral_betas: int
    genders: dict[str, GenderTransfer]
    inputs: dict[str, dict]  # gender -> {"name", "sha256", "vertices", "betas"}
    error_samples: int
    error_seed: int

    def report(self) -> dict:
        """JSON-friendly summary (no arrays except the short per-basis residual lists)."""
        return {
            "neutral_betas": self.neutral_betas,
            "inputs": self.inputs,
            "error_samples": self.error_samples,
            "error_seed": self.error_seed,
            "genders": {
                g: {"betas": int(t.matrix.shape[0]), "residuals": t.residuals, "transfer_error": t.transfer_error}
                for g, t in self.genders.items()
            },
        }


def fit_gender_transfer(
    gendered: ShapeModel, neutral: ShapeModel, gender: str, samples: int = ERROR_SAMPLES, seed: int = ERROR_SEED
) -> GenderTransfer:
    """Least-squares ``o_g``, ``M_g`` mapping ``gendered``'s betas into ``neutral``'s."""
    check_same_vertices({gender: gendered, "neutral": neutral})
    s_n = neutral.basis_flat()
    rank = np.linalg.matrix_rank(s_n)
    if rank < neutral.betas:
        raise InsufficientData(
            f"the neutral shape basis has rank {rank} < {neutral.betas} betas, so the transfer "
            "is not unique; use a model whose shapedirs are linearly independent",
            path=neutral.path,
        )
    d_t = gendered.template_flat() - neutral.template_flat()
    s_g = gendered.basis_flat()
    # One factorisation for the offset and every basis vector: columns [T_g − T_n, S_g].
    sol, *_ = np.linalg.lstsq(s_n, np.column_stack([d_t, s_g]), rcond=None)
    offset = sol[:, 0]
    matrix = sol[:, 1:].T  # (K_g, K_n): row i expresses gendered basis vector i in S_n
    r_t = d_t - s_n @ offset
    r_s = s_g - s_n @ matrix.T
    t_dist = np.linalg.norm(r_t.reshape(-1, 3), axis=1)
    residuals = {
        "template_rms_mm": 1000.0 * float(np.sqrt(np.mean(t_dist**2))),
        "template_max_mm": 1000.0 * float(t_dist.max()),
        "template_relative": _ratio(np.linalg.norm(r_t), np.linalg.norm(d_t)),
        "basis_relative": [
            _ratio(a, b) for a, b in zip(np.linalg.norm(r_s, axis=0), np.linalg.norm(s_g, axis=0), strict=True)
        ],
    }
    error = transfer_error(r_t, r_s, samples, seed)
    return GenderTransfer(gender, offset, matrix, residuals, error)


def fit_body_transfer(
    models: dict[str, ShapeModel], samples: int = ERROR_SAMPLES, seed: int = ERROR_SEED
) -> BodyTransferFit:
    """Fit male and female into the neutral model: ``models`` maps male/female/neutral → model."""
    for key in (*GENDERED, "neutral"):
        if key not in models:
            raise BadArgument(f"no {key} model given; fit-body needs male, female and neutral model files")
    if samples < 1:
        raise BadArgument(f"the transfer-error report needs at least 1 sample, got {samples}")
    check_same_vertices(models)
    neutral = models["neutral"]
    genders = {g: fit_gender_transfer(models[g], neutral, g, samples, seed) for g in GENDERED}
    return BodyTransferFit(neutral.betas, genders, {g: m.info() for g, m in sorted(models.items())}, samples, seed)


def transfer_error(r_template: np.ndarray, r_basis: np.ndarray, samples: int, seed: int) -> dict:
    """RMS and max vertex distance (mm) of the transfer for ``samples`` random ``β_g ~ N(0, I)``.

    ``r_template`` (3V,) and ``r_basis`` (3V, K_g) are the fit residuals: the vertex error of
    shape ``β`` is exactly ``r_template + r_basis · β`` (everything else cancels), so no mesh is
    rebuilt. Seeded, so the report is reproducible.
    """
    rng = np.random.default_rng(seed)
    betas = rng.standard_normal((samples, r_basis.shape[1]))
    sq_sum, worst, count = 0.0, 0.0, 0
    for start in range(0, samples, _CHUNK):
        err = r_template[None] + betas[start : start + _CHUNK] @ r_basis.T  # (B, 3V)
        dist2 = np.square(err.reshape(err.shape[0], -1, 3)).sum(axis=2)  # (B, V) m²
        sq_sum += float(dist2.sum())
        worst = max(worst, float(dist2.max()))
        count += dist2.size
    return {
        "rms_mm": 1000.0 * float(np.sqrt(sq_sum / count)),
        "max_mm": 1000.0 * float(np.sqrt(worst)),
        "samples": samples,
        "seed": seed,
    }


def transfer_betas(offset: np.ndarray, matrix: np.ndarray, betas: np.ndarray) -> np.ndarray:
    """Gendered betas (..., k) → neutral betas (..., K_n): ``o_g + β_g · M_g``.

    ``k`` may be less than K_g: the missing trailing betas are zero (the SMPL convention for a
    shorter beta vector). More than K_g betas is an error: the model has no such components.
    """
    betas = np.asarray(betas, dtype=np.float64)
    if betas.ndim == 0:
        raise BadShape("betas must be a vector (..., K), got a scalar")
    k_g = matrix.shape[0]
    k = betas.shape[-1]
    if k > k_g:
        raise BadShape(f"{k} betas given but the gendered model has {k_g} shape components")
    if not np.isfinite(betas).all():
        raise NonFiniteValues("betas hold NaN or Inf")
    return offset + betas @ matrix[:k]


def _ratio(a: float | np.floating, b: float | np.floating) -> float:
    # b == 0 means the target was zero, and least squares then fits it exactly (a == 0).
    return float(a / b) if b > 0 else 0.0
