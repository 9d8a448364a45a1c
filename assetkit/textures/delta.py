"""Colour differences between skin tones, chosen by name through :data:`METRICS`.

- ``redmean``: the "redmean" weighted Euclidean distance on 8-bit sRGB-encoded values
  (T. Riemersma, "Colour metric", CompuPhase, 2019),
  ``ΔC = sqrt((2 + r̄/256)·ΔR² + 4·ΔG² + (2 + (255 − r̄)/256)·ΔB²)``, ``r̄ = (R1 + R2) / 2``.
  Erratum: the source report prints the first term as ``(2 + r̄/256) + ΔR²``; the weight
  multiplies ΔR², as in Riemersma's original.
- ``ciede2000``: CIEDE2000 ΔE00 on CIELAB (D65) values (colour-science's ``delta_E``).

Each metric names the statistic it compares (``srgb8_mean`` or ``lab_mean``), so a caller
holding a texture's statistics picks the right column with :func:`metric_column`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import BadArgument


def redmean_delta(rgb1: np.ndarray, rgb2: np.ndarray) -> np.ndarray:
    """Redmean ΔC between 8-bit sRGB-encoded colours (0..255 scale, float OK), shapes
    broadcasting to (..., 3); returns (...) float (float32 stays float32)."""
    a = np.asarray(rgb1)
    b = np.asarray(rgb2)
    dtype = np.result_type(a.dtype, b.dtype, np.float32)
    a = a.astype(dtype, copy=False)
    b = b.astype(dtype, copy=False)
    rbar = (a[..., 0] + b[..., 0]) * dtype.type(0.5)
    dr = a[..., 0] - b[..., 0]
    dg = a[..., 1] - b[..., 1]
    db = a[..., 2] - b[..., 2]
    w_r = dtype.type(2.0) + rbar / dtype.type(256.0)
    w_b = dtype.type(2.0) + (dtype.type(255.0) - rbar) / dtype.type(256.0)
    with np.errstate(invalid="ignore"):  # NaN/Inf inputs give NaN/Inf, not a warning per call
        return np.sqrt(w_r * dr * dr + dtype.type(4.0) * dg * dg + w_b * db * db)


def redmean_delta_sq_pairwise(rgb1: np.ndarray, rgb2: np.ndarray) -> np.ndarray:
    """Squared redmean ΔC between every colour of ``rgb1`` (n, 3) and of ``rgb2`` (m, 3),
    (n, m) float32: the search kernel of matching (monotone in ΔC, so no square root per pair).

    With colours centred on 128 (``x' = x - 128``; differences are unchanged and
    ``r̄ = 128 + (R1' + R2')/2``), ``ΔC² = a·ΔR² + 4ΔG² + b·ΔB² + (R1' + R2')(ΔR² − ΔB²)/512``
    with ``a = 2 + 128/256``, ``b = 2 + 127/256``: a cubic polynomial in the two colours, so it
    factors as ``F @ G.T`` over ten monomial features per side — one BLAS product instead of a
    dozen passes over the (n, m) block. Centring keeps the monomials below 128³, so float32
    products err by < 0.5 (8-bit units²); callers needing exact values use :func:`redmean_delta`.
    """
    a_ = np.asarray(rgb1, dtype=np.float64) - 128.0
    b_ = np.asarray(rgb2, dtype=np.float64) - 128.0
    r, g, bl = a_[:, 0], a_[:, 1], a_[:, 2]
    R, G, B = b_[:, 0], b_[:, 1], b_[:, 2]
    wa, wb = 2.0 + 128.0 / 256.0, 2.0 + 127.0 / 256.0
    one_f, one_b = np.ones_like(r), np.ones_like(R)
    face = np.stack([one_f, r, r * r, r**3, g, g * g, bl, bl * bl, r * bl, r * bl * bl], axis=1)
    body = np.stack(
        [
            wa * R * R + 4 * G * G + wb * B * B + (R**3 - R * B * B) / 512,  # x 1
            -2 * wa * R - (R * R + B * B) / 512,  # x r
            wa - R / 512,  # x r²
            one_b / 512,  # x r³
            -8 * G,  # x g
            4 * one_b,  # x g²
            -2 * wb * B + 2 * R * B / 512,  # x b
            wb - R / 512,  # x b²
            2 * B / 512,  # x r b
            -one_b / 512,  # x r b²
        ],
        axis=1,
    )
    return face.astype(np.float32) @ np.ascontiguousarray(body.T, dtype=np.float32)


def ciede2000_delta(lab1: npt.ArrayLike, lab2: npt.ArrayLike) -> np.ndarray:
    """CIEDE2000 ΔE00 between CIELAB colours, shapes broadcasting to (..., 3); float64."""
    import os

    os.environ.setdefault("COLOUR_SCIENCE__FILTER_USAGE_WARNINGS", "True")
    import colour

    a, b = np.broadcast_arrays(np.asarray(lab1, dtype=np.float64), np.asarray(lab2, dtype=np.float64))
    return np.asarray(colour.delta_E(a, b, method="CIE 2000"), dtype=np.float64)


# name -> (statistic compared, function, default bound used when no --max-delta is given)
METRICS = {
    "redmean": ("srgb8_mean", redmean_delta, 20.0),
    "ciede2000": ("lab_mean", ciede2000_delta, 3.0),
}


def validate_metric(method: str) -> str:
    """``method`` if it names a metric, else :class:`BadArgument` listing the valid ones."""
    if method not in METRICS:
        raise BadArgument(f"unknown colour metric {method!r}; expected one of {', '.join(sorted(METRICS))}")
    return method


def metric_column(method: str) -> str:
    """The statistic a metric compares: ``srgb8_mean`` (redmean) or ``lab_mean`` (ciede2000)."""
    return METRICS[validate_metric(method)][0]


def default_max_delta(method: str) -> float:
    """The bound used when none is given: redmean 20 (8-bit units), ciede2000 3 ΔE00."""
    return METRICS[validate_metric(method)][2]


def delta(c1: np.ndarray, c2: np.ndarray, method: str = "redmean") -> np.ndarray:
    """Colour difference by ``method``; inputs are in that metric's space (see module doc)."""
    return METRICS[validate_metric(method)][1](c1, c2)
