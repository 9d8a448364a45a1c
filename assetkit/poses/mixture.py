"""The fitted pose mixture, and the split of components that mix a T-pose hold with motion.

With a handful of classes, EM often models a calibration hold, its transition into a take and
the take's first movement as one elongated Gaussian (the transition frames join them), so a
component is half T-pose, half motion, and neither answer for the whole of it is right. Each
component whose mean is not T-pose-like but that holds frames near the rest pose is fitted
again as two Gaussians (EM on its own frames); when one half is T-pose-like and the other is
not, the split is kept. The classes users see stay the fitted ones (a split component's two
halves keep its class number); only the T-pose probability uses the halves.

Densities are computed here in numpy (as scikit-learn does, from the Cholesky factors of the
precisions), so the mixture can hold components that were not fitted together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .tpose import component_rest_distances

NEAR_SHARE = 0.05  # a component is examined when this share of its frames is near the rest pose
SPLIT_FRAMES = 5_000  # at most about this many of a component's frames fit its two halves


@dataclass
class Mixture:
    """Gaussian mixture in PCA space: ``weights`` (M,), ``means`` (M, d), ``covariances``
    (M, d, d); ``parent`` (M,) the fitted class each component belongs to."""

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    parent: np.ndarray

    def __post_init__(self) -> None:
        d = self.means.shape[1]
        chol = np.linalg.cholesky(self.covariances)
        # prec_chol = L^-T, so (z - mu) @ prec_chol is the whitened offset
        self._prec_chol = np.linalg.solve(chol, np.broadcast_to(np.eye(d), chol.shape)).transpose(0, 2, 1)
        self._log_norm = (
            np.log(self.weights)
            - 0.5 * d * np.log(2 * np.pi)
            + np.log(np.diagonal(self._prec_chol, axis1=1, axis2=2)).sum(axis=1)
        )

    def predict_proba(self, z: np.ndarray) -> np.ndarray:
        """(n, d) -> (n, M) responsibilities, float64 rows summing to 1."""
        z = np.asarray(z, dtype=np.float64)
        logp = np.empty((z.shape[0], self.weights.size))
        for k in range(self.weights.size):
            y = (z - self.means[k]) @ self._prec_chol[k]
            logp[:, k] = self._log_norm[k] - 0.5 * np.einsum("ij,ij->i", y, y)
        logp -= logp.max(axis=1, keepdims=True)
        p = np.exp(logp)
        p /= p.sum(axis=1, keepdims=True)
        return p


def split_mixed_components(
    gmm, z: np.ndarray, cosines: np.ndarray, threshold: float, seed: int, reg: float
) -> tuple[Mixture, np.ndarray, np.ndarray]:
    """The fitted ``gmm`` (scikit-learn, full covariances) with its mixed components split.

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
            weights.append(gmm.weights_[k : k + 1])
            means.append(gmm.means_[k : k + 1])
            covs.append(gmm.covariances_[k : k + 1])
            parent.append([k])
        else:
            weights.append(gmm.weights_[k] * halves.weights_)
            means.append(halves.means_)
            covs.append(halves.covariances_)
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
    from sklearn.mixture import GaussianMixture

    d = z.shape[1]
    # A strided subset bounds the cost: the split only needs the halves' shapes.
    rows = np.flatnonzero(member)
    rows = rows[:: max(1, rows.size // SPLIT_FRAMES)]
    zk, ck, groups = z[rows], cosines[rows], near[rows]
    if min(int(groups.sum()), int((~groups).sum())) <= d:
        return None
    init_means = np.stack([zk[groups].mean(0), zk[~groups].mean(0)])
    init_prec = np.stack([np.linalg.inv(np.cov(zk[g], rowvar=False) + reg * np.eye(d)) for g in (groups, ~groups)])
    sub = GaussianMixture(
        2,
        covariance_type="full",
        reg_covar=reg,
        max_iter=100,
        weights_init=np.array([groups.mean(), 1 - groups.mean()]),
        means_init=init_means,
        precisions_init=(init_prec + init_prec.transpose(0, 2, 1)) / 2,
        init_params="random_from_data",
        random_state=seed,
    ).fit(zk)
    sw, _ = component_rest_distances(ck, sub.predict_proba(zk))
    return sub if (sw <= threshold).sum() == 1 and np.all(sub.weights_ > 0) else None
