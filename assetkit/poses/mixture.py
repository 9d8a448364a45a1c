"""The fitted pose mixture, and the split of components that mix a T-pose hold with motion.

With a handful of classes, EM often models a calibration hold, its transition into a take and
the take's first movement as one elongated Gaussian (the transition frames join them), so a
component is half T-pose, half motion, and neither answer for the whole of it is right. Each
component whose mean is not T-pose-like but that holds frames near the rest pose is fitted
again as two Gaussians (EM on its own frames); when one half is T-pose-like and the other is
not, the split is kept. The classes users see stay the fitted ones (a split component's two
halves keep its class number); only the T-pose probability uses the halves.

The halves are fitted by the same numpy EM as the classes (:mod:`.gmm`); the resulting
:class:`~.gmm.Mixture` holds components that were not fitted together.
"""

from __future__ import annotations

import numpy as np

from .gmm import Mixture, fit_em
from .tpose import component_rest_distances

__all__ = ["Mixture", "split_mixed_components"]

NEAR_SHARE = 0.05  # a component is examined when this share of its frames is near the rest pose
SPLIT_FRAMES = 5_000  # at most about this many of a component's frames fit its two halves


def split_mixed_components(
    gmm: Mixture, z: np.ndarray, cosines: np.ndarray, threshold: float, seed: int, reg: float
) -> tuple[Mixture, np.ndarray, np.ndarray]:
    """The fitted ``gmm`` (full covariances) with its mixed components split.

    ``z`` (n, d) the fit frames in PCA space, ``cosines`` (n, 21) their joint-angle cosines
    (:func:`~.tpose.joint_cosines`). Returns ``(mixture, worst (M,), per_joint (M, 21))``,
    the rest distances of the mixture's components (radians).
    """

    resp = gmm.predict_proba(z)
    worst, per_joint = component_rest_distances(cosines, resp)
    label = np.argmax(resp, axis=1)
    near = np.arccos(np.clip(cosines.min(axis=1), -1.0, 1.0)) <= threshold  # every joint near rest
    weights, means, covs, parent = [], [], [], []
    d = z.shape[1]
    for k in range(gmm.n_components):
        member = label == k
        halves = None
        n_near = int((near & member).sum())
        n_far = int(member.sum()) - n_near
        least = max(d + 1, NEAR_SHARE * member.sum())
        if np.isfinite(worst[k]) and n_near >= least and n_far >= least:
            halves = _split(z, cosines, near, member, threshold, seed, reg)
        if halves is None:
            weights.append(gmm.weights[k : k + 1])
            means.append(gmm.means[k : k + 1])
            covs.append(gmm.covariances[k : k + 1])
            parent.append([k])
        else:
            weights.append(gmm.weights[k] * halves.weights)
            means.append(halves.means)
            covs.append(halves.covariances)
            parent.append([k, k])
    mixture = Mixture(
        np.concatenate(weights), np.concatenate(means), np.concatenate(covs), np.concatenate(parent).astype(np.int32)
    )
    if mixture.weights.size == gmm.n_components:
        return mixture, worst, per_joint
    worst, per_joint = component_rest_distances(cosines, mixture.predict_proba(z))
    return mixture, worst, per_joint


def _split(z, cosines, near, member, threshold: float, seed: int, reg: float):
    """Two Gaussians fitted on one component's frames (EM from its near-rest and other frames),
    or None unless exactly one half is T-pose-like."""
    d = z.shape[1]
    # A strided subset bounds the cost: the split only needs the halves' shapes.
    rows = np.flatnonzero(member)
    rows = rows[:: max(1, rows.size // SPLIT_FRAMES)]
    zk, ck, groups = z[rows], cosines[rows], near[rows]
    if min(int(groups.sum()), int((~groups).sum())) <= d:
        return None
    sub = fit_em(
        zk,
        np.array([groups.mean(), 1 - groups.mean()]),
        np.stack([zk[groups].mean(0), zk[~groups].mean(0)]),
        np.stack([np.cov(zk[g], rowvar=False) + reg * np.eye(d) for g in (groups, ~groups)]),
        reg,
    )
    sw, _ = component_rest_distances(ck, sub.predict_proba(zk))
    return sub if (sw <= threshold).sum() == 1 and np.all(sub.weights > 0) else None
