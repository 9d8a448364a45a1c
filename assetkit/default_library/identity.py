"""Synthetic identity sources for the embedded default library, with a planted, known truth.

Written under ``sources/identity/`` (not ingested; :func:`after_ingest` fits them):

- ``smplh_{male,female,neutral}.npz``: SMPL-H-format model files (``v_template``,
  ``shapedirs`` (V,3,16), ``posedirs``, ``J_regressor``, ``weights``, ``kintree_table``,
  ``f``) on a crude 1.7 m body-like tube of :data:`VERTICES` vertices, in metres. The gendered
  models are planted as ``T_g = T_n + S_n · o_g + e_g`` and ``S_g = S_n · M_gᵀ + E_g`` with
  ``e_g``, ``E_g`` orthogonal to the neutral basis: least squares then recovers ``o_g`` and
  ``M_g`` exactly, and the residual (what the neutral model cannot express, a few mm) is known.
- ``face_identities.parquet``: N × 48 face identity coefficients with ``gender`` and ``id``
  columns; male and female rows come from Gaussians with distinct means.

:func:`planted` regenerates the truth from the seed, for tests.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

RINGS, SEGMENTS = 60, 50
VERTICES = RINGS * SEGMENTS  # 3000
BETAS = 16  # SMPL-H's shape components
JOINTS = 52  # SMPL-H: 22 body + 2 × 15 hand
POSE_BASIS = 9 * (JOINTS - 1)  # posedirs width, 459
HEIGHT = 1.7  # m
FACE_DIMS = 48
FACE_ROWS = {"male": 160, "female": 150, "neutral": 20, "unspecified": 10}
RESIDUAL_MM = 2.0  # RMS size of the planted non-neutral part of each gendered template


def _tube() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Template (V,3) m, faces (F,3), and per-vertex height (0..1) and angle (rad)."""
    h = np.repeat(np.linspace(0.0, 1.0, RINGS), SEGMENTS)
    theta = np.tile(np.linspace(0.0, 2 * np.pi, SEGMENTS, endpoint=False), RINGS)
    # Radius profile: legs, hips, waist, chest, neck, head (a body-like silhouette).
    knots = np.array([0.0, 0.45, 0.52, 0.62, 0.72, 0.82, 0.87, 0.93, 1.0])
    radii = np.array([0.06, 0.11, 0.17, 0.14, 0.17, 0.12, 0.06, 0.10, 0.02])
    r = np.interp(h, knots, radii)
    v = np.column_stack([r * np.cos(theta), HEIGHT * h, 0.7 * r * np.sin(theta)])
    ring = np.arange(RINGS - 1)[:, None] * SEGMENTS
    seg = np.arange(SEGMENTS)[None]
    a, b = ring + seg, ring + (seg + 1) % SEGMENTS
    c, d = a + SEGMENTS, b + SEGMENTS
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3)])
    return v, faces.astype(np.int32), h, theta


def _smooth_fields(h: np.ndarray, theta: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` smooth displacement fields (3V, count), each of RMS length 1 per vertex."""
    feats = np.column_stack(
        [
            h**p * trig
            for p in range(4)
            for trig in (np.ones_like(theta), np.cos(theta), np.sin(theta), np.cos(2 * theta))
        ]
    )
    radial = np.column_stack([np.cos(theta), np.zeros_like(theta), np.sin(theta)])
    up = np.array([0.0, 1.0, 0.0])
    out = np.empty((h.size * 3, count))
    for k in range(count):
        f_r, f_u = feats @ rng.normal(size=feats.shape[1]), feats @ rng.normal(size=feats.shape[1])
        disp = radial * f_r[:, None] + up[None] * f_u[:, None]
        out[:, k] = (disp / np.sqrt(np.mean(np.sum(disp**2, axis=1)))).reshape(-1)
    return out


def _orthogonal_to(basis: np.ndarray, fields: np.ndarray) -> np.ndarray:
    """``fields`` minus their least-squares projection onto ``basis``'s column space."""
    coef, *_ = np.linalg.lstsq(basis, fields, rcond=None)
    return fields - basis @ coef


def planted(seed: int) -> dict:
    """The synthetic models and the planted relation: arrays keyed ``T_<g>``, ``S_<g>`` (3V,[K]),
    ``o_<g>`` (K,), ``M_<g>`` (K, K), ``e_<g>`` (3V,), ``E_<g>`` (3V, K) for g in male, female."""
    rng = np.random.default_rng([seed, 8])
    v, faces, h, theta = _tube()
    # Neutral basis: component k moves vertices by ~2 cm × 0.8^k RMS per unit beta, like PCA's decay.
    s_n = _smooth_fields(h, theta, BETAS, rng) * (0.02 * 0.8 ** np.arange(BETAS))[None]
    out = {"faces": faces, "T_neutral": v.reshape(-1), "S_neutral": s_n}
    for g, sign in (("male", 1.0), ("female", -1.0)):
        o = sign * np.concatenate([[1.5, 0.8, -0.4], rng.normal(0, 0.3, BETAS - 3)])
        m = np.eye(BETAS) * rng.uniform(0.8, 1.1, BETAS) + rng.normal(0, 0.08, (BETAS, BETAS))
        extra = _orthogonal_to(s_n, _smooth_fields(h, theta, BETAS + 1, rng))
        e = extra[:, 0] * (RESIDUAL_MM / 1000.0) / np.sqrt(np.mean(np.sum(extra[:, 0].reshape(-1, 3) ** 2, 1)))
        big = 0.03 * np.linalg.norm(s_n, axis=0).mean()  # the basis's unexplained part: ~3 % of its size
        ee = extra[:, 1:] / np.linalg.norm(extra[:, 1:], axis=0) * big * 0.8 ** np.arange(BETAS)
        out.update(
            {
                f"o_{g}": o,
                f"M_{g}": m,
                f"e_{g}": e,
                f"E_{g}": ee,
                f"T_{g}": v.reshape(-1) + s_n @ o + e,
                f"S_{g}": s_n @ m.T + ee,
            }
        )
    return out


def _model_arrays(template: np.ndarray, basis: np.ndarray, faces: np.ndarray) -> dict[str, np.ndarray]:
    """The members of an SMPL-H ``model.npz`` for one template (3V,) and basis (3V, K)."""
    v = template.reshape(-1, 3)
    ring_of = np.arange(VERTICES) // SEGMENTS
    joint_ring = np.linspace(0, RINGS - 1, JOINTS).round().astype(int)
    regressor = (ring_of[None] == joint_ring[:, None]).astype(np.float64)
    regressor /= regressor.sum(axis=1, keepdims=True)
    nearest = np.abs(ring_of[:, None] - joint_ring[None]).argmin(axis=1)
    weights = np.eye(JOINTS)[nearest]
    parents = np.concatenate([[np.iinfo(np.uint32).max], np.arange(JOINTS - 1)])  # root's parent, as SMPL-H
    return {
        "v_template": v,
        "shapedirs": basis.reshape(VERTICES, 3, -1),
        "posedirs": np.zeros((VERTICES, 3, POSE_BASIS), dtype=np.float32),  # unused here; real layout
        "J_regressor": regressor,
        "weights": weights,
        "kintree_table": np.stack([parents, np.arange(JOINTS)]).astype(np.int64),
        "f": faces.astype(np.uint32),
    }


def _face_table(path: Path, rng: np.random.Generator) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    d = FACE_DIMS
    spectrum = 0.9 ** np.arange(d)
    axis = rng.normal(size=d)
    axis *= 0.8 / np.linalg.norm(axis)  # the male-female mean gap, ~1.6 sd of the top component
    rows, labels = [], []
    for label, n in FACE_ROWS.items():
        q, _ = np.linalg.qr(rng.normal(size=(d, d)))
        scale = spectrum * (1.1 if label == "male" else 1.0)
        mean = {"male": axis, "female": -axis}.get(label, np.zeros(d))
        rows.append(mean + (rng.standard_normal((n, d)) * scale) @ q.T)
        labels += [label] * n
    x = np.concatenate(rows)
    order = rng.permutation(x.shape[0])
    x, labels = x[order], [labels[i] for i in order]
    cols = {"id": pa.array([f"face-{i:04d}" for i in range(x.shape[0])]), "gender": pa.array(labels)}
    cols.update({f"c{j:03d}": pa.array(x[:, j]) for j in range(d)})
    pq.write_table(pa.table(cols), str(path), compression="zstd")


def make_sources(folder: Path, seed: int) -> list[Path]:
    """Write the synthetic model files and face table; nothing here is ingested, so ``[]``."""
    from ..identity.fits import EMBEDDED, FACE_TABLE, MODEL_FILES
    from ..identity.store import npz_bytes

    out = folder / EMBEDDED.name
    out.mkdir(parents=True, exist_ok=True)
    truth = planted(seed)
    for g, name in MODEL_FILES.items():
        # Deterministic npz bytes: the fit records each file's sha256.
        (out / name).write_bytes(npz_bytes(_model_arrays(truth[f"T_{g}"], truth[f"S_{g}"], truth["faces"])))
    _face_table(out / FACE_TABLE, np.random.default_rng([seed, 9]))
    return []


def after_ingest(library, sources: Path, seed: int) -> None:
    """Fit body transfer and face Gaussians from the files above, so sampling works at once."""
    from ..identity.fits import FACE_TABLE, MODEL_FILES, fit_body_into, fit_face_into

    folder = sources / "identity"
    fit_body_into(library, {g: folder / name for g, name in MODEL_FILES.items()})
    fit_face_into(library, folder / FACE_TABLE)
