"""Gendered → neutral body shape transfer: planted recovery, residuals, error report, API."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assetkit.errors import BadArgument, BadShape, InsufficientData, MissingKey, NonFiniteValues
from assetkit.identity.body_transfer import fit_body_transfer, fit_gender_transfer, transfer_betas
from assetkit.identity.fits import fit_body_into
from assetkit.identity.smplh_model import ShapeModel, read_shape_model
from assetkit.identity.store import body_path, load_body_fit
from assetkit.library import Library
from tests.identity_fixtures import model_arrays, planted_models, write_models


def _shape(t: np.ndarray, s: np.ndarray, name: str = "m.npz") -> ShapeModel:
    return ShapeModel(name, name, "sha256:" + "0" * 64, t, s)


def _read_all(paths: dict) -> dict:
    return {g: read_shape_model(p) for g, p in paths.items()}


def test_recovers_planted_offset_and_matrix(tmp_path):
    arrays, truth = planted_models(v=150, k_n=10, k_g={"male": 8, "female": 12})
    fit = fit_body_transfer(_read_all(write_models(tmp_path, arrays)), samples=50)
    assert fit.neutral_betas == 10
    for g in ("male", "female"):
        t = fit.genders[g]
        assert t.matrix.shape == (truth[g]["M"].shape[0], 10)
        np.testing.assert_allclose(t.offset, truth[g]["o"], atol=1e-9)
        np.testing.assert_allclose(t.matrix, truth[g]["M"], atol=1e-9)
        # An exact relation leaves nothing: residuals and transfer error at rounding level.
        assert t.residuals["template_rms_mm"] < 1e-9
        assert max(t.residuals["basis_relative"]) < 1e-9
        assert t.transfer_error["max_mm"] < 1e-9


def test_hand_computed_residuals_and_transfer_error():
    # Two vertices, one neutral beta moving vertex 0 by 1 cm in x.
    t_n = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    s_n = np.zeros((2, 3, 1))
    s_n[0, 0, 0] = 0.01
    # Male template: vertex 0 +5 mm x (= 0.5 neutral betas), vertex 1 +3 mm y (unexpressible).
    t_m = t_n + np.array([[0.005, 0, 0], [0, 0.003, 0]])
    s_m = np.zeros((2, 3, 2))
    s_m[0, 0, 0] = 0.02  # = 2 neutral betas
    s_m[0, 0, 1] = 0.01  # = 1 neutral beta ...
    s_m[1, 2, 1] = 0.004  # ... plus 4 mm in z on vertex 1 per unit beta, unexpressible
    t = fit_gender_transfer(_shape(t_m, s_m), _shape(t_n, s_n), "male", samples=500, seed=3)
    np.testing.assert_allclose(t.offset, [0.5])
    np.testing.assert_allclose(t.matrix, [[2.0], [1.0]])
    r = t.residuals
    assert r["template_rms_mm"] == pytest.approx(np.sqrt(9 / 2))  # (0² + 3²)/2 mm² over 2 vertices
    assert r["template_max_mm"] == pytest.approx(3.0)
    assert r["template_relative"] == pytest.approx(3 / np.hypot(5, 3))
    assert r["basis_relative"] == pytest.approx([0.0, 4 / np.hypot(10, 4)])
    # Vertex 1's error for shape β is (0, 3 mm, 4 mm · β₁); vertex 0's is zero.
    b1 = np.random.default_rng(3).standard_normal((500, 2))[:, 1]
    assert t.transfer_error["rms_mm"] == pytest.approx(np.sqrt((9 + 16 * np.mean(b1**2)) / 2))
    assert t.transfer_error["max_mm"] == pytest.approx(np.sqrt(9 + 16 * np.max(b1**2)))
    assert (t.transfer_error["samples"], t.transfer_error["seed"]) == (500, 3)


def test_imperfect_relation_reports_planted_residual(tmp_path):
    arrays, truth = planted_models(v=200, k_n=10, residual=0.002, seed=4)
    fit = fit_body_transfer(_read_all(write_models(tmp_path, arrays)), samples=200)
    for g in ("male", "female"):
        t = fit.genders[g]
        # The residual is orthogonal to the neutral basis, so o_g, M_g are still exact ...
        np.testing.assert_allclose(t.offset, truth[g]["o"], atol=1e-9)
        np.testing.assert_allclose(t.matrix, truth[g]["M"], atol=1e-9)
        # ... and the report shows exactly the planted 2 mm RMS and 1 % basis residual.
        assert t.residuals["template_rms_mm"] == pytest.approx(2.0)
        np.testing.assert_allclose(t.residuals["basis_relative"], 0.01 / np.sqrt(1 + 0.01**2), rtol=1e-9)
        assert t.transfer_error["rms_mm"] > 2.0
        assert t.transfer_error["max_mm"] > t.transfer_error["rms_mm"]


@settings(max_examples=25, deadline=None)
@given(v=st.integers(4, 30), k_n=st.integers(1, 6), k_g=st.integers(1, 8), seed=st.integers(0, 2**16))
def test_transfer_reproduces_gendered_mesh_when_exact(v, k_n, k_g, seed):
    rng = np.random.default_rng(seed)
    t_n, s_n = rng.normal(size=(v, 3)), rng.normal(size=(3 * v, k_n))
    o, m = rng.normal(size=k_n), rng.normal(size=(k_g, k_n))
    t_g, s_g = t_n.reshape(-1) + s_n @ o, s_n @ m.T
    t = fit_gender_transfer(
        _shape(t_g.reshape(v, 3), s_g.reshape(v, 3, k_g)), _shape(t_n, s_n.reshape(v, 3, k_n)), "male", samples=1
    )
    betas_g = rng.normal(size=(5, k_g))
    betas_n = transfer_betas(t.offset, t.matrix, betas_g)
    mesh_g = t_g + betas_g @ s_g.T
    mesh_n = t_n.reshape(-1) + betas_n @ s_n.T
    np.testing.assert_allclose(mesh_n, mesh_g, atol=1e-8 * (1 + np.abs(mesh_g).max()))


def test_transfer_betas_over_arrays():
    offset, matrix = np.array([1.0, -1.0]), np.array([[1.0, 2.0], [0.0, 1.0], [3.0, 0.0]])
    np.testing.assert_allclose(transfer_betas(offset, matrix, [1.0, 1.0, 1.0]), [5.0, 2.0])
    batch = np.arange(12.0).reshape(2, 2, 3)
    out = transfer_betas(offset, matrix, batch)
    assert out.shape == (2, 2, 2)
    np.testing.assert_allclose(out[1, 0], transfer_betas(offset, matrix, batch[1, 0]))
    # Fewer betas than the model has: the missing ones are zero.
    np.testing.assert_allclose(transfer_betas(offset, matrix, [2.0]), transfer_betas(offset, matrix, [2.0, 0, 0]))
    with pytest.raises(BadShape, match="4 betas given but the gendered model has 3"):
        transfer_betas(offset, matrix, np.zeros(4))
    with pytest.raises(NonFiniteValues):
        transfer_betas(offset, matrix, [np.nan])
    with pytest.raises(BadShape, match="scalar"):
        transfer_betas(offset, matrix, 1.0)


def test_rank_deficient_neutral_basis_refused():
    t = np.zeros((3, 3))
    s = np.zeros((3, 3, 2))
    s[:, :, 0] = 1.0
    s[:, :, 1] = 2.0  # a multiple of the first: no unique transfer
    with pytest.raises(InsufficientData, match="rank 1 < 2"):
        fit_gender_transfer(_shape(t, s[:, :, :1]), _shape(t, s, "neutral.npz"), "male")


def test_fit_needs_three_models_and_samples(tmp_path):
    arrays, _ = planted_models(v=10, k_n=2)
    models = _read_all(write_models(tmp_path, arrays))
    with pytest.raises(BadArgument, match="no female model"):
        fit_body_transfer({g: m for g, m in models.items() if g != "female"})
    with pytest.raises(BadArgument, match="at least 1 sample"):
        fit_body_transfer(models, samples=0)


def test_fit_body_into_library_and_round_trip(tmp_path):
    arrays, truth = planted_models(v=40, k_n=5)
    paths = write_models(tmp_path / "models", arrays)
    lib = Library(tmp_path / "lib")
    stored = fit_body_into(lib, paths, samples=20)
    loaded = load_body_fit(lib)
    assert loaded.fit_hash == stored.fit_hash and loaded.path == body_path(lib)
    for g in ("male", "female"):
        np.testing.assert_array_equal(loaded.fit.genders[g].matrix, stored.fit.genders[g].matrix)
        assert loaded.fit.genders[g].residuals == stored.fit.genders[g].residuals
    assert loaded.meta["inputs"]["male"]["sha256"] == read_shape_model(paths["male"]).sha256
    # Refitting the same files gives the same bytes and hash.
    before = body_path(lib).read_bytes()
    assert fit_body_into(lib, paths, samples=20).fit_hash == stored.fit_hash
    assert body_path(lib).read_bytes() == before


@pytest.mark.parametrize("bad", ["nan", "vertices", "missing"])
def test_bad_model_writes_nothing(tmp_path, bad):
    arrays, _ = planted_models(v=20, k_n=3)
    if bad == "nan":
        arrays["female"]["v_template"][3, 0] = np.nan
    elif bad == "vertices":
        arrays["female"] = model_arrays(np.zeros((21, 3)), np.ones((21, 3, 3)))
    else:
        del arrays["female"]["shapedirs"]
    paths = write_models(tmp_path / "models", arrays)
    lib = Library(tmp_path / "lib")
    with pytest.raises((NonFiniteValues, BadShape, MissingKey)) as exc:
        fit_body_into(lib, paths)
    assert "female.npz" in str(exc.value)
    assert not (tmp_path / "lib").exists()


def test_partial_file_arguments_refused(tmp_path):
    arrays, _ = planted_models(v=10, k_n=2)
    paths = write_models(tmp_path, arrays)
    with pytest.raises(BadArgument, match="missing --female --neutral"):
        fit_body_into(Library(tmp_path / "lib"), {"male": paths["male"], "female": None})
    with pytest.raises(BadArgument, match="no embedded synthetic models"):
        fit_body_into(Library(tmp_path / "lib"), {})
