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
# The feet's height in the model frame: SMPL's template has its origin near the pelvis (the pelvis
# joint about 0.22 m below it, the feet about 1.1 m), and recipe tables place cameras and ground
# planes with that frame in mind (assetkit.interchange.skeleton), so the tube stands where SMPL does.
FEET_Y = -1.10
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
    v = np.column_stack([r * np.cos(theta), FEET_Y + HEIGHT * h, 0.7 * r * np.sin(theta)])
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


# The SMPL-H joint tree (parents of joints 0..51), so the synthetic body poses like SMPL-H.
_SMPLH_PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19) + tuple(
    p for wrist, first in ((20, 22), (21, 37)) for f in range(5) for p in (wrist, first + 3 * f, first + 3 * f + 1)
)
# Tube height (0..1) of each body joint and the side it sits on (+1 the body's left, x > 0; -1 right; 0 axis).
# The tube has no arms: every arm and hand joint sits at the shoulder edge and no vertex follows it.
_JOINT_HEIGHT_SIDE = {
    0: (0.50, 0), 1: (0.46, 1), 2: (0.46, -1), 3: (0.58, 0), 4: (0.26, 1), 5: (0.26, -1), 6: (0.66, 0),
    7: (0.05, 1), 8: (0.05, -1), 9: (0.74, 0), 10: (0.015, 1), 11: (0.015, -1), 12: (0.86, 0),
    13: (0.80, 1), 14: (0.80, -1), 15: (0.91, 0),
}  # fmt: skip
# Skinning bands, bottom up: (lowest tube height, joint on the left side, joint on the right side).
_BANDS = ((0.0, 7, 8), (0.06, 4, 5), (0.26, 1, 2), (0.48, 0, 0), (0.58, 3, 3), (0.66, 6, 6), (0.74, 9, 9),
          (0.84, 12, 12), (0.88, 15, 15))  # fmt: skip
BLEND = 0.015  # half-width (tube height) of the blend between neighbouring bands
# UV layout: tube height bands -> (region of the clothing UV atlas, split into left/right halves).
FACE_FROM = 0.88  # the head, above this tube height, uses the face texture's UV space (0..1)


def _joint_of(h: np.ndarray, left: np.ndarray) -> np.ndarray:
    """(V,) joint that moves a vertex at tube height ``h`` on the left (bool) or right half."""
    lows = np.array([b[0] for b in _BANDS])
    band = np.searchsorted(lows, h, side="right") - 1
    return np.where(left, np.array([b[1] for b in _BANDS])[band], np.array([b[2] for b in _BANDS])[band])


def _skin_weights(h: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(V, 52) linear-blend skinning weights: the band's joint, box-blended over +-BLEND in height
    and across the legs' left/right split, rows summing to 1."""
    side = np.cos(theta)  # +1 at the body's left (x > 0)
    weights = np.zeros((h.size, JOINTS))
    rows = np.arange(h.size)
    for dh in (-BLEND, 0.0, BLEND):
        for ds in (-0.25, 0.0, 0.25):
            np.add.at(weights, (rows, _joint_of(np.clip(h + dh, 0.0, 1.0), side + ds > 0)), 1.0 / 9.0)
    return weights


def _joint_regressor(h: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(52, V): each joint the mean of the vertices of one ring (or of its left/right half) at the
    joint's tube height, so joints follow the shaped surface as SMPL-H's regressor does."""
    ring_h = np.linspace(0.0, 1.0, RINGS)
    reg = np.zeros((JOINTS, h.size))
    for j in range(JOINTS):
        height, side = _JOINT_HEIGHT_SIDE.get(j, (0.82, 1 if (j in (16, 18, 20) or 22 <= j < 37) else -1))
        ring = ring_h[np.abs(ring_h - height).argmin()]
        sel = np.isclose(h, ring) & ((side == 0) | (np.sign(np.cos(theta)) == side))
        reg[j, sel] = 1.0 / sel.sum()
    return reg


def uv_layout(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tube's UV layout: ``vt`` (3F, 2) one UV per face corner (u right, v up), ``ft`` (F, 3)
    indices into ``vt``, and ``face_region`` (F,) bool, True for head faces.

    Below :data:`FACE_FROM` the tube is laid out on the clothing atlas of
    :data:`assetkit.default_library.clothing.UV_REGIONS` (torso, pelvis; thighs, shins and
    feet split into the body's left and right halves), so garment maps and body textures land
    where they were painted; the head uses the face texture's 0..1 square, the face forward (+z).
    """
    from .clothing import UV_REGIONS

    ring, seg = faces // SEGMENTS, faces % SEGMENTS
    seg = np.where((seg.max(1, keepdims=True) - seg.min(1, keepdims=True) > 1) & (seg == 0), SEGMENTS, seg)
    h = ring / (RINGS - 1)
    theta = seg * (2 * np.pi / SEGMENTS)  # (F, 3), continuous within each face
    hc, tc = h.mean(1), theta.mean(1)
    uv = np.zeros(faces.shape + (2,))
    head = hc >= FACE_FROM
    # Head: u around the head centred on the face (theta = pi/2 is +z), v up the head.
    rel = theta - np.pi / 2
    rel -= 2 * np.pi * np.round((tc[:, None] - np.pi / 2) / (2 * np.pi))
    uv[..., 0] = np.where(head[:, None], 0.5 - rel / (2 * np.pi), 0.0)
    uv[..., 1] = np.where(head[:, None], 0.04 + 0.92 * (h - FACE_FROM) / (1 - FACE_FROM), 0.0)
    bands = (  # lowest tube height, region (full circle) or (left, right) regions
        (0.0, ("foot_l", "foot_r")),
        (0.06, ("shin_l", "shin_r")),
        (0.25, ("thigh_l", "thigh_r")),
        (0.45, "pelvis"),
        (0.55, "torso"),
        (FACE_FROM, None),
    )
    for (lo, region), (hi, _) in zip(bands[:-1], bands[1:], strict=True):
        sel = ~head & (hc >= lo) & (hc < hi)
        v_rel = (h[sel] - lo) / (hi - lo)
        if isinstance(region, str):
            boxes = np.array([UV_REGIONS[region]] * int(sel.sum()))
            u_rel = theta[sel] / (2 * np.pi)
        else:  # left half: theta in (-pi/2, pi/2); right half: (pi/2, 3pi/2)
            left = np.cos(tc[sel]) > 0
            boxes = np.array([UV_REGIONS[region[0] if lf else region[1]] for lf in left])
            t = theta[sel] - np.where(left, 0.0, np.pi)[:, None]
            t -= 2 * np.pi * np.round(t.mean(1, keepdims=True) / (2 * np.pi))
            u_rel = (t + np.pi / 2) / np.pi
        u_rel, v_rel = np.clip(u_rel, 0.0, 1.0), np.clip(v_rel, 0.0, 1.0)
        uv[sel, :, 0] = boxes[:, None, 0] + u_rel * (boxes[:, None, 2] - boxes[:, None, 0])
        uv[sel, :, 1] = boxes[:, None, 1] + v_rel * (boxes[:, None, 3] - boxes[:, None, 1])
    vt = uv.reshape(-1, 2)
    ft = np.arange(vt.shape[0], dtype=np.int32).reshape(-1, 3)
    return vt, ft, head


def _model_arrays(template: np.ndarray, basis: np.ndarray, faces: np.ndarray) -> dict[str, np.ndarray]:
    """The members of an SMPL-H ``model.npz`` for one template (3V,) and basis (3V, K), plus the UV
    layout as SMPL-X's npz release carries it (``vt`` (T,2), ``ft`` (F,3))."""
    v = template.reshape(-1, 3)
    _, _, h, theta = _tube()
    vt, ft, _ = uv_layout(faces)
    parents = np.array(_SMPLH_PARENTS, dtype=np.int64)
    parents[0] = np.iinfo(np.uint32).max  # the root's parent, as SMPL-H stores it
    return {
        "v_template": v,
        "shapedirs": basis.reshape(VERTICES, 3, -1),
        "posedirs": np.zeros((VERTICES, 3, POSE_BASIS), dtype=np.float32),  # unused here; real layout
        "J_regressor": _joint_regressor(h, theta),
        "weights": _skin_weights(h, theta),
        "kintree_table": np.stack([parents, np.arange(JOINTS)]).astype(np.int64),
        "f": faces.astype(np.uint32),
        "vt": vt,
        "ft": ft,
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
