"""Tiny SMPL-H model files and face tables with a planted truth, for the identity tests.

Models are small (V of tens to hundreds of vertices) npz files in the real SMPL-H key layout;
the planted gendered models are exact linear functions of the neutral one unless a residual
orthogonal to the neutral basis is asked for.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.conftest import make_tree


def model_arrays(template: np.ndarray, basis: np.ndarray, joints: int = 4, **overrides) -> dict:
    """Members of an SMPL-H ``model.npz``: template (V,3), basis (V,3,K), the rest plausible."""
    v = template.shape[0]
    d = {
        "v_template": template,
        "shapedirs": basis,
        "posedirs": np.zeros((v, 3, 9 * (joints - 1))),
        "J_regressor": np.full((joints, v), 1.0 / v),
        "weights": np.full((v, joints), 1.0 / joints),
        "kintree_table": np.stack([np.arange(-1, joints - 1), np.arange(joints)]),
        "f": np.zeros((1, 3), dtype=np.int32),
    }
    d.update(overrides)
    return {k: val for k, val in d.items() if val is not None}


def orthogonal_part(basis_flat: np.ndarray, fields: np.ndarray) -> np.ndarray:
    coef, *_ = np.linalg.lstsq(basis_flat, fields, rcond=None)
    return fields - basis_flat @ coef


def planted_models(v: int = 120, k_n: int = 10, k_g: dict | None = None, residual: float = 0.0, seed: int = 0):
    """Neutral, male, female arrays with ``T_g = T_n + S_n o_g (+ e_g)``, ``S_g = S_n M_gᵀ (+ E_g)``.

    ``residual``: RMS metres per vertex of the planted ``e_g`` (orthogonal to the neutral
    basis); ``E_g`` gets 1 % of each gendered basis vector's norm. Returns (arrays, truth).
    """
    k_g = k_g or {"male": 8, "female": 12}
    rng = np.random.default_rng(seed)
    t_n = rng.normal(0, 0.3, (v, 3))
    s_n = rng.normal(0, 0.01, (3 * v, k_n))
    arrays = {"neutral": model_arrays(t_n, s_n.reshape(v, 3, k_n))}
    truth = {}
    for g, k in k_g.items():
        o = rng.normal(0, 1, k_n)
        m = rng.normal(0, 0.5, (k, k_n))
        t_g = t_n.reshape(-1) + s_n @ o
        s_g = s_n @ m.T
        e = np.zeros(3 * v)
        big_e = np.zeros((3 * v, k))
        if residual:
            extra = orthogonal_part(s_n, rng.normal(size=(3 * v, k + 1)))
            e = extra[:, 0] * residual / np.sqrt(np.mean(np.sum(extra[:, 0].reshape(v, 3) ** 2, 1)))
            big_e = extra[:, 1:] / np.linalg.norm(extra[:, 1:], axis=0) * 0.01 * np.linalg.norm(s_g, axis=0)
        truth[g] = {"o": o, "M": m, "e": e, "E": big_e}
        arrays[g] = model_arrays((t_g + e).reshape(v, 3), (s_g + big_e).reshape(v, 3, k))
    return arrays, truth


def write_models(folder: Path, arrays: dict) -> dict[str, Path]:
    """Write ``<gender>.npz`` per entry; returns gender -> path."""
    make_tree(folder, {f"{g}.npz": a for g, a in arrays.items()})
    return {g: folder / f"{g}.npz" for g in arrays}


def face_rows(n_male: int, n_female: int, dims: int, n_other: int = 0, seed: int = 0):
    """Coefficients (N, D) and labels: male mean +1, female mean −1 in every coefficient."""
    rng = np.random.default_rng(seed)
    x = np.concatenate(
        [
            rng.normal(1.0, 1.0, (n_male, dims)),
            rng.normal(-1.0, 0.5, (n_female, dims)),
            rng.normal(0.0, 1.0, (n_other, dims)),
        ]
    )
    labels = ["male"] * n_male + ["female"] * n_female + ["neutral"] * n_other
    return x, labels


def write_face_parquet(path: Path, x: np.ndarray, labels, extra: dict | None = None) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = {"gender": pa.array(labels)}
    cols.update({f"c{j:03d}": pa.array(x[:, j]) for j in range(x.shape[1])})
    cols.update(extra or {})
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table(cols), str(path))
    return path
