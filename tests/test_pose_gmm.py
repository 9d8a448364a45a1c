"""The numpy PCA, k-means and EM behind the pose classes (assetkit.poses.gmm), against known answers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assetkit.poses.gmm import PCA, Mixture, fit_em, kmeans, m_step, nearest


def _two_blobs(n: int = 4000, seed: int = 0):
    """Two well-separated 2-D Gaussians with known weights, means and covariances."""
    rng = np.random.default_rng(seed)
    w = np.array([0.3, 0.7])
    mu = np.array([[-4.0, 0.0], [3.0, 2.0]])
    cov = np.array([[[1.0, 0.5], [0.5, 1.0]], [[0.5, 0.0], [0.0, 2.0]]])
    k = (rng.random(n) < w[1]).astype(int)
    z = np.empty((n, 2))
    for j in (0, 1):
        z[k == j] = rng.multivariate_normal(mu[j], cov[j], size=int((k == j).sum()))
    return z, k, w, mu, cov


def test_em_recovers_a_known_mixture():
    z, _, w, mu, cov = _two_blobs()
    start = Mixture(np.array([0.5, 0.5]), np.array([[-1.0, 0.0], [1.0, 0.0]]), np.stack([np.eye(2)] * 2))
    fit = fit_em(z, start.weights, start.means, start.covariances, reg=1e-6)
    order = np.argsort(fit.means[:, 0])
    assert fit.converged and 1 < fit.iterations < 100
    np.testing.assert_allclose(fit.weights[order], w, atol=0.03)
    np.testing.assert_allclose(fit.means[order], mu, atol=0.1)
    np.testing.assert_allclose(fit.covariances[order], cov, atol=0.15)


def test_density_matches_the_gaussian_formula():
    """log(w N(z | mu, S)) by hand for one 2-D component."""
    mix = Mixture(
        np.array([0.25, 0.75]), np.array([[0.0, 0.0], [1.0, 2.0]]), np.array([np.eye(2), [[2.0, 0.0], [0.0, 0.5]]])
    )
    z = np.array([[1.0, 1.0]])
    # component 1: d = (0, -1); S^-1 = diag(0.5, 2) -> quad = 2; |S| = 1
    expected = np.log(0.75) - np.log(2 * np.pi) - 0.5 * np.log(1.0) - 0.5 * 2.0
    assert mix.log_joint(z)[0, 1] == pytest.approx(expected, abs=1e-12)
    p = mix.predict_proba(z)
    assert p.sum() == pytest.approx(1.0) and p[0, 1] > p[0, 0]


def test_m_step_of_hard_assignments_is_the_sample_statistics():
    z, k, *_ = _two_blobs(500)
    resp = np.eye(2)[k]
    mix = m_step(z, resp, reg=0.0)
    for j in (0, 1):
        np.testing.assert_allclose(mix.means[j], z[k == j].mean(0), rtol=1e-9)
        np.testing.assert_allclose(mix.covariances[j], np.cov(z[k == j], rowvar=False, bias=True), rtol=1e-7)
    np.testing.assert_allclose(mix.weights, np.bincount(k) / k.size)


def test_kmeans_finds_separated_clusters_and_is_deterministic():
    z, k, *_ = _two_blobs()
    c1, c2 = kmeans(z, 2, seed=3), kmeans(z, 2, seed=3)
    assert np.array_equal(c1, c2)
    label = nearest(z, c1)
    agree = max((label == k).mean(), (label != k).mean())
    assert agree > 0.99


def test_pca_of_a_known_covariance():
    """Axes of an anisotropic Gaussian rotated by 30 degrees: the first component is the long axis."""
    rng = np.random.default_rng(1)
    a = np.deg2rad(30.0)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    x = (rng.normal(size=(20000, 2)) * [3.0, 0.5]) @ rot.T + [5.0, -1.0]
    pca = PCA.fit(x.astype(np.float32), 2)
    np.testing.assert_allclose(pca.mean, [5.0, -1.0], atol=0.05)
    assert abs(abs(pca.components[0] @ rot[:, 0]) - 1.0) < 1e-3
    assert np.all(pca.components[np.arange(2), np.argmax(np.abs(pca.components), axis=1)] > 0)  # sign convention
    z = pca.transform(x.astype(np.float32))
    assert z[:, 0].std() == pytest.approx(3.0, rel=0.03) and z[:, 1].std() == pytest.approx(0.5, rel=0.03)
    np.testing.assert_allclose(pca.transform(x.astype(np.float32)), pca.transform(x), atol=1e-4)  # float32 projection


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 5))
def test_responsibilities_are_a_distribution(seed, k):
    rng = np.random.default_rng(seed)
    d = 3
    a = rng.normal(size=(k, d, d))
    covs = a @ a.transpose(0, 2, 1) + 0.1 * np.eye(d)
    mix = Mixture(rng.dirichlet(np.ones(k)), rng.normal(size=(k, d)) * 5, covs)
    p = mix.predict_proba(rng.normal(size=(50, d)) * 10)
    assert np.all(p >= 0) and np.allclose(p.sum(1), 1.0)
