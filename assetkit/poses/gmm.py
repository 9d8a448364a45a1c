"""Gaussian mixtures in numpy for the pose classes: PCA, a k-means start and full-covariance EM.

The textbook algorithms (Bishop, *Pattern Recognition and Machine Learning*, §12.1 and §9.2;
k-means++ seeding, Arthur & Vassilvitskii 2007), written here rather than taken from
scikit-learn because importing scikit-learn cost 1.5 s of a ~12 s ``classify-poses`` on a quiet
machine and 5–7 s on a loaded one, and because the fit must be the same bytes on any thread
count: every reduction here has a fixed order (``np.bincount`` sums, GEMMs under the one BLAS
thread :func:`~assetkit.poses.classify.fit_classes` runs with).

Conventions: data ``z`` (n, d) float64; a mixture's ``weights`` (K,), ``means`` (K, d),
``covariances`` (K, d, d). Densities are computed from the Cholesky factors of the
covariances, so a mixture can hold components that were not fitted together (:mod:`.mixture`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

EM_TOL = 1e-3  # convergence: change of the mean log-likelihood per frame between iterations
EM_MAX_ITER = 100
KMEANS_ITER = 30
BLOCK = 1 << 16  # rows per block of the covariance sums (bounds float64 temporaries)


@dataclass
class Mixture:
    """Gaussian mixture: ``weights`` (M,), ``means`` (M, d), ``covariances`` (M, d, d);
    ``parent`` (M,) the fitted class each component belongs to (``arange(M)`` for a plain
    fit); ``converged``/``iterations`` of the EM run that produced it (None if not fitted)."""

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    parent: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int32))
    converged: bool | None = None
    iterations: int | None = None

    def __post_init__(self) -> None:
        if self.parent.size == 0:
            self.parent = np.arange(self.weights.size, dtype=np.int32)
        d = self.means.shape[1]
        chol = np.linalg.cholesky(self.covariances)
        # prec_chol = L^-T, so (z - mu) @ prec_chol is the whitened offset
        self._prec_chol = np.linalg.solve(chol, np.broadcast_to(np.eye(d), chol.shape)).transpose(0, 2, 1)
        self._log_norm = (
            np.log(self.weights)
            - 0.5 * d * np.log(2 * np.pi)
            + np.log(np.diagonal(self._prec_chol, axis1=1, axis2=2)).sum(axis=1)
        )
        m = self.weights.size
        self._stacked = np.ascontiguousarray(self._prec_chol.transpose(1, 0, 2).reshape(d, m * d))  # (d, M d)
        self._offsets = np.einsum("kd,kde->ke", self.means, self._prec_chol).reshape(m * d)

    @property
    def n_components(self) -> int:
        return int(self.weights.size)

    def log_joint(self, z: np.ndarray) -> np.ndarray:
        """(n, d) -> (n, M) ``log(weight_m N(z | mean_m, cov_m))``.

        The whitened offsets of all components come from one GEMM per block of rows,
        ``z @ [P_1 .. P_M] - [mu_1 P_1 .. mu_M P_M]`` (``P_m`` the precision's Cholesky
        factor), instead of M passes of ``(z - mu_m) @ P_m``: the E step over every frame of
        a library is memory-bound, and this reads ``z`` once."""
        z = np.asarray(z, dtype=np.float64)
        m, d = self.means.shape
        logp = np.empty((z.shape[0], m))
        for a in range(0, z.shape[0], BLOCK):
            y = z[a : a + BLOCK] @ self._stacked
            y -= self._offsets
            y *= y
            np.sum(y.reshape(-1, m, d), axis=2, out=logp[a : a + BLOCK])
        logp *= -0.5
        logp += self._log_norm
        return logp

    def predict_proba(self, z: np.ndarray) -> np.ndarray:
        """(n, d) -> (n, M) responsibilities, float64 rows summing to 1."""
        return _normalise(self.log_joint(z))[0]


def _normalise(logp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Responsibilities (n, M) from log joint densities, and each row's log-likelihood (n,)."""
    top = logp.max(axis=1, keepdims=True)
    p = np.exp(logp - top)
    total = p.sum(axis=1, keepdims=True)
    p /= total
    return p, (np.log(total) + top)[:, 0]


def fit_em(
    z: np.ndarray,
    weights: np.ndarray,
    means: np.ndarray,
    covariances: np.ndarray,
    reg: float,
    max_iter: int = EM_MAX_ITER,
    tol: float = EM_TOL,
) -> Mixture:
    """EM of a full-covariance mixture from the given start, until the mean log-likelihood
    per frame changes by less than ``tol`` (or ``max_iter`` iterations). ``reg`` is added to
    every covariance's diagonal (keeps components of few frames invertible)."""
    z = np.asarray(z, dtype=np.float64)
    mix = Mixture(np.asarray(weights, np.float64), np.asarray(means, np.float64), np.asarray(covariances, np.float64))
    previous, converged, iterations = -np.inf, False, 0
    while iterations < max_iter and not converged:
        iterations += 1
        resp, loglik = _normalise(mix.log_joint(z))  # E step
        mix = m_step(z, resp, reg)
        current = float(loglik.mean())
        converged = abs(current - previous) < tol
        previous = current
    mix.converged, mix.iterations = converged, iterations
    return mix


def m_step(z: np.ndarray, resp: np.ndarray, reg: float) -> Mixture:
    """Weights, means and covariances (plus ``reg`` on the diagonal) from responsibilities ``resp`` (n, K)."""
    n, d = z.shape
    nk = resp.sum(axis=0) + 10 * np.finfo(np.float64).eps
    means = (resp.T @ z) / nk[:, None]
    covs = np.empty((nk.size, d, d))
    for k in range(nk.size):
        diff = z - means[k]
        weighted = diff.T * resp[:, k]
        covs[k] = weighted @ diff
        covs[k] /= nk[k]
        covs[k].flat[:: d + 1] += reg
    return Mixture(nk / n, means, covs)


def kmeans(z: np.ndarray, k: int, seed: int, max_iter: int = KMEANS_ITER) -> np.ndarray:
    """(k, d) centres: k-means++ seeding from ``np.random.default_rng(seed)``, then Lloyd
    iterations until no centre moves (an emptied cluster keeps its centre)."""
    z = np.asarray(z, dtype=np.float64)
    n = z.shape[0]
    rng = np.random.default_rng([seed, 0x6B6D])  # "km"
    centres = np.empty((k, z.shape[1]))
    centres[0] = z[rng.integers(n)]
    d2 = ((z - centres[0]) ** 2).sum(axis=1)
    for j in range(1, k):
        # D^2 sampling by inverse CDF (one uniform per centre: the same picks on any machine)
        cdf = np.cumsum(d2)
        i = min(int(np.searchsorted(cdf, rng.random() * cdf[-1], side="right")), n - 1)
        centres[j] = z[i]
        d2 = np.minimum(d2, ((z - centres[j]) ** 2).sum(axis=1))
    for _ in range(max_iter):
        label = nearest(z, centres)
        counts = np.bincount(label, minlength=k)
        moved = centres.copy()
        for c in range(z.shape[1]):
            sums = np.bincount(label, weights=z[:, c], minlength=k)
            moved[counts > 0, c] = sums[counts > 0] / counts[counts > 0]
        if np.array_equal(moved, centres):
            break
        centres = moved
    return centres


def nearest(z: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """(n,) index of each row's nearest centre (squared Euclidean distance)."""
    d2 = (z * z).sum(axis=1)[:, None] - 2.0 * z @ centres.T + (centres * centres).sum(axis=1)[None]
    return np.argmin(d2, axis=1)


@dataclass
class PCA:
    """Principal axes of the fit features: ``mean`` (D,), ``components`` (k, D) orthonormal
    rows by decreasing variance, each signed so its largest-magnitude entry is positive."""

    mean: np.ndarray
    components: np.ndarray

    @classmethod
    def fit(cls, x: np.ndarray, dims: int) -> PCA:
        """From the covariance's eigenvectors (``x`` (n, D), any float dtype; sums in float64 blocks)."""
        n, width = x.shape
        mean = np.zeros(width)
        for a in range(0, n, BLOCK):
            mean += np.asarray(x[a : a + BLOCK], dtype=np.float64).sum(axis=0)
        mean /= n
        cov = np.zeros((width, width))
        for a in range(0, n, BLOCK):
            xc = np.asarray(x[a : a + BLOCK], dtype=np.float64) - mean
            cov += xc.T @ xc
        cov /= max(n - 1, 1)
        _, vectors = np.linalg.eigh(cov)
        comps = vectors[:, ::-1][:, :dims].T.copy()
        signs = np.sign(comps[np.arange(comps.shape[0]), np.argmax(np.abs(comps), axis=1)])
        comps *= np.where(signs == 0, 1.0, signs)[:, None]
        return cls(mean, comps)

    @property
    def dims(self) -> int:
        return int(self.components.shape[0])

    def transform(self, x: np.ndarray) -> np.ndarray:
        """(n, D) -> (n, k) float64 coordinates on the principal axes. Float32 input (the
        features) is projected in float32 (one GEMM over the data as it is, no float64 copy;
        the coordinates keep ~1e-6 of their unit range) and centred in float64."""
        x = np.asarray(x)
        if x.dtype != np.float32:
            return (np.asarray(x, dtype=np.float64) - self.mean) @ self.components.T
        z = (x @ self.components.T.astype(np.float32)).astype(np.float64)
        z -= self.mean @ self.components.T
        return z
