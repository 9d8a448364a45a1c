"""Pose classes: a Gaussian mixture over body-pose features, and which classes are T-poses.

Mocap sessions start and end in the canonical T-pose, so uniform sampling over-represents it.
We fit a GMM (numpy, :mod:`.gmm`; one initial mean at the T-pose, the others from k-means) on
continuous 6D features of body joints 1..21 (root excluded), after a PCA to ``PCA_DIMS``
dimensions (full covariances in 126 dimensions are slow to fit and poorly conditioned on 200k
frames), on a deterministic subsample.

A component is a **T-pose component** by what it is, not by where the zero pose falls: its
mean pose is compared with the rest pose joint by joint (:mod:`.tpose`), and the component is
T-pose-like when its *worst* joint is within ``tpose_threshold`` radians. Real calibration
holds vary by subject, so they may split over several components; every T-pose-like component
counts, components mixing a hold with motion are split (:mod:`.mixture`), and a frame's
``tpose_prob`` is its summed responsibility over the T-pose components. A library without
T-poses has no T-pose component and nothing is down-weighted.

Stored in ``data/poses/classes/`` (one folder, replaced atomically): ``model.npz`` (PCA and
GMM parameters, per-component rest distances), ``class.npy`` (N,) int32, ``tpose_prob.npy``
(N,) float32, ``interest.npy`` (N,) float32 (radians), ``meta.json`` (pose catalog hash,
parameters, counts, the T-pose components and their distances). Arrays follow the global
frame order of :class:`~assetkit.poses.frames.FrameIndex`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_folder
from ..errors import BadArgument, LibraryError
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from ..schema import POSE_CLASSES_READABLE, POSE_CLASSES_SCHEMA_VERSION
from . import layout as L
from . import paths
from .features import body_6d, body_features, tpose_features
from .frames import FrameIndex
from .mixture import split_mixed_components
from .tpose import DEFAULT_TPOSE_THRESHOLD, check_tpose_threshold, component_rest_distances, joint_cosines

PCA_DIMS = 16  # a T-pose cluster separates in far fewer; EM cost grows with the square
DEFAULT_COMPONENTS = 8
DEFAULT_SUBSAMPLE = 200_000
REG_COVAR = 1e-4
COARSE = 10  # the warm start fits every 10th fit frame first
# How classes are fitted: stored classes fitted otherwise are refitted, not reused. "numpy-em":
# PCA, k-means++ and EM of assetkit.poses.gmm (until 2026-12-15 scikit-learn's, whose fits
# differ in the last bits and in the k-means start).
FIT_METHOD = "numpy-em:pca16-kmeans++tpose-init-warm1/10-em-split-mixed"
CHUNK = 1 << 16


@dataclass
class PoseClasses:
    """Per-frame classes of one pose catalog state. Arrays are (N,) in global frame order.

    ``tpose_prob`` is the summed responsibility of the T-pose components ``tpose_classes``
    (empty when no component is T-pose-like); ``rest_distance`` (K,) each component mean's
    worst-joint geodesic distance from the rest pose, radians.
    """

    klass: np.ndarray
    tpose_prob: np.ndarray
    interest: np.ndarray
    tpose_classes: list[int]
    rest_distance: np.ndarray
    meta: dict

    @property
    def is_tpose(self) -> np.ndarray:
        """(N,) bool: frames more likely T-pose than not (``tpose_prob >= 0.5``)."""
        return self.tpose_prob >= 0.5

    def counts(self) -> dict[str, int]:
        return {str(k): int(c) for k, c in enumerate(np.bincount(self.klass, minlength=self.meta["components"]))}


def classes_dir(library: Library) -> Path:
    return paths.classes_dir(library)


def poses_hash(library: Library) -> str:
    return library.content_hash(("poses",))


def fit_classes(
    library: Library,
    components: int = DEFAULT_COMPONENTS,
    seed: int = 0,
    subsample: int = DEFAULT_SUBSAMPLE,
    tpose_threshold: float = DEFAULT_TPOSE_THRESHOLD,
    progress: ProgressSink = NULL_PROGRESS,
) -> PoseClasses:
    """Fit the GMM, find its T-pose components, classify every frame and store the result
    (caller holds the write lock)."""
    if components < 2:
        raise BadArgument(f"--components must be at least 2, got {components}")
    if not isinstance(seed, int | np.integer) or not 0 <= seed < 2**32:
        raise BadArgument(f"--seed must be an integer in [0, 2**32), got {seed}")
    if subsample < 10 * components:
        raise BadArgument(f"--subsample must be at least 10 x components ({10 * components}), got {subsample}")
    check_tpose_threshold(tpose_threshold)
    content = poses_hash(library)
    index = FrameIndex.open(library)
    n = index.n_frames
    if n < 10 * components:
        raise BadArgument(f"{n} frames are too few to fit {components} pose classes")
    from threadpoolctl import threadpool_limits

    # One BLAS thread throughout: the same bytes on any core count (BLAS reductions may round
    # differently with 1 or 2 threads), and on a loaded machine the many 16x16 LAPACK calls of
    # EM run ~8x faster than with threads contending for the cores.
    with threadpool_limits(limits=1):
        return _fit(library, index, content, components, seed, subsample, tpose_threshold, progress)


def _fit(
    library: Library,
    index: FrameIndex,
    content: str,
    components: int,
    seed: int,
    subsample: int,
    tpose_threshold: float,
    progress: ProgressSink,
) -> PoseClasses:
    from .gmm import PCA, fit_em

    n = index.n_frames
    rng = np.random.default_rng(seed)
    fit_rows = np.sort(rng.choice(n, size=subsample, replace=False)) if n > subsample else np.arange(n)
    with progress.task("fit pose classes", total=3, unit="steps") as t:
        # In chunks: Rodrigues on 200k x 21 joints at once needs gigabytes of temporaries.
        parts, cos_parts = [], []
        for i in range(0, fit_rows.size, CHUNK):
            body = index.gather("pose", fit_rows[i : i + CHUNK])[:, L.BODY]
            parts.append(body_6d(body))
            cos_parts.append(joint_cosines(body).astype(np.float32))
        x = np.concatenate(parts)
        cosines = np.concatenate(cos_parts)
        del parts, cos_parts
        t.advance()
        pca = PCA.fit(x, min(PCA_DIMS, x.shape[1]))
        z = pca.transform(x)
        t.advance()
        # Warm start: EM from the k-means start on every COARSE-th fit frame, then EM on all of
        # them from that solution, which converges in a few iterations instead of ~100.
        coarse = z[::COARSE] if z.shape[0] >= COARSE * 100 * components else z
        w0, m0, c0 = _initial_params(coarse, pca.transform(tpose_features()), components, seed, REG_COVAR)
        gmm = fit_em(coarse, w0, m0, c0, REG_COVAR)
        warm_frames = int(coarse.shape[0]) if coarse is not z else 0
        if warm_frames:
            gmm = fit_em(z, gmm.weights, gmm.means, gmm.covariances, REG_COVAR)
        del coarse
        t.advance()
    class_worst, class_joint = component_rest_distances(cosines, gmm.predict_proba(z))
    mixture, worst, per_joint = split_mixed_components(gmm, z, cosines, tpose_threshold, seed, REG_COVAR)
    del x, z, cosines
    tpose_parts = [int(m) for m in np.flatnonzero(worst <= tpose_threshold)]
    tpose_classes = sorted({int(mixture.parent[m]) for m in tpose_parts})
    klass = np.empty(n, dtype=np.int32)
    tprob = np.empty(n, dtype=np.float32)
    interest = np.empty(n, dtype=np.float32)
    with progress.task("classify frames", total=n, unit="frames") as t:
        for first, rows in index.iter_column("pose", CHUNK):
            body = rows[:, L.BODY]
            feats, angles = body_features(body)
            proba = mixture.predict_proba(pca.transform(feats))
            by_class = np.zeros((proba.shape[0], components))
            for m, k in enumerate(mixture.parent):  # fixed order: the same sums on any machine
                by_class[:, k] += proba[:, m]
            sl = slice(first, first + rows.shape[0])
            klass[sl] = np.argmax(by_class, axis=1)
            q = np.zeros(proba.shape[0])
            for m in tpose_parts:
                q += proba[:, m]
            tprob[sl] = np.minimum(q, 1.0)
            interest[sl] = angles.mean(axis=1)
            t.advance(rows.shape[0])
    split = np.bincount(mixture.parent, minlength=components) > 1
    meta = {
        "schema_version": POSE_CLASSES_SCHEMA_VERSION,
        "poses_content_hash": content,
        "components": components,
        "seed": seed,
        "subsample": int(fit_rows.size),
        "subsample_requested": int(subsample),
        "tpose_threshold": float(tpose_threshold),
        "frames": n,
        "tpose_classes": tpose_classes,
        "tpose_components": [
            {
                "class": int(mixture.parent[m]),
                "rest_distance": round(float(worst[m]), 6),
                "worst_joint": L.BODY_JOINTS[1 + int(per_joint[m].argmax())],
                "weight": round(float(mixture.weights[m]), 6),
                "part_of_split_class": bool(split[mixture.parent[m]]),
            }
            for m in tpose_parts
        ],
        # None for a class no frame belongs to (strict JSON has no infinity)
        "rest_distance": {str(k): round(float(d), 6) if np.isfinite(d) else None for k, d in enumerate(class_worst)},
        "rest_worst_joint": {
            str(k): L.BODY_JOINTS[1 + int(j)] if np.isfinite(class_worst[k]) else ""
            for k, j in enumerate(class_joint.argmax(1))
        },
        "split_classes": [int(k) for k in np.flatnonzero(split)],
        "fit_method": FIT_METHOD,
        "warm_start_frames": warm_frames,
        "pca_dims": pca.dims,
        "converged": bool(gmm.converged),
        "iterations": int(gmm.iterations or 0),
        "counts": {str(k): int(c) for k, c in enumerate(np.bincount(klass, minlength=components))},
        "tpose_share": float(np.mean(tprob, dtype=np.float64)),
    }
    model = {
        "pca_mean": pca.mean,
        "pca_components": pca.components,
        "weights": mixture.weights,
        "means": mixture.means,
        "covariances": mixture.covariances,
        "parent_class": mixture.parent,
        "rest_distance_per_joint": per_joint,
    }
    _write(classes_dir(library), meta, model, klass, tprob, interest)
    return PoseClasses(klass, tprob, interest, tpose_classes, class_worst, meta)


def _initial_params(
    z: np.ndarray, tpose: np.ndarray, components: int, seed: int, reg: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Initial ``(weights (K,), means (K, d), covariances (K, d, d))``: k-means centres for
    ``components - 1`` components plus one at the canonical T-pose, each frame assigned to the
    nearest of them, and weights and covariances estimated from that assignment.

    EM from k-means++ alone often leaves a tight T-pose cluster inside a broad component (a
    local optimum); seeding one mean at the T-pose lets EM find that cluster when the data
    has one. Weights and covariances come from the same assignment as the means, so EM starts
    from matched pairs (estimated from another labelling, they would empty components).
    Membership is still decided by the fitted mixture; which components are T-poses by their
    fitted means (:mod:`.tpose`).
    """
    from .gmm import kmeans, nearest

    means = np.vstack([kmeans(z, components - 1, seed), tpose])
    label = nearest(z, means)
    d = z.shape[1]
    total = np.cov(z, rowvar=False).reshape(d, d) + reg * np.eye(d)
    counts = np.bincount(label, minlength=components).astype(np.float64)
    covariances = np.empty((components, d, d))
    for k in range(components):
        member = z[label == k]
        # Fewer frames than dimensions give a singular covariance: use the data's own.
        covariances[k] = np.cov(member, rowvar=False).reshape(d, d) + reg * np.eye(d) if member.shape[0] > d else total
    weights = np.maximum(counts, 1.0)
    return weights / weights.sum(), means, covariances


def _write(folder: Path, meta: dict, model: dict, klass, tprob, interest) -> None:
    # The whole folder is replaced by one rename, so readers never see a mix of two fits.
    with atomic_folder(folder, replace=True) as tmp:
        np.savez(tmp / "model.npz", **model)
        np.save(tmp / "class.npy", klass)
        np.save(tmp / "tpose_prob.npy", tprob)
        np.save(tmp / "interest.npy", interest)
        (tmp / "meta.json").write_text(json.dumps(meta, sort_keys=True, indent=1) + "\n")


def load_classes(library: Library) -> PoseClasses | None:
    """The stored classes if they were fitted on the library's current pose catalog, else None."""
    folder = classes_dir(library)
    try:
        meta = json.loads((folder / "meta.json").read_text())
    except (OSError, ValueError):
        return None
    if meta.get("schema_version") not in POSE_CLASSES_READABLE or meta.get("poses_content_hash") != poses_hash(library):
        return None  # an older fit (e.g. one T-pose class by the zero pose) is refitted, not misread
    try:
        klass = np.load(folder / "class.npy", allow_pickle=False)
        tprob = np.load(folder / "tpose_prob.npy", allow_pickle=False)
        interest = np.load(folder / "interest.npy", allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise LibraryError(f"pose classes are unreadable ({exc}); run `assetkit classify-poses`", path=folder) from None
    if not (klass.shape == tprob.shape == interest.shape == (meta["frames"],)):
        return None
    dist = np.array([meta["rest_distance"][str(k)] for k in range(meta["components"])], dtype=np.float64)
    dist[np.isnan(dist)] = np.inf  # None: a class no frame belongs to
    return PoseClasses(klass, tprob, interest, [int(k) for k in meta["tpose_classes"]], dist, meta)


def ensure_classes(
    library: Library,
    components: int = DEFAULT_COMPONENTS,
    seed: int = 0,
    subsample: int = DEFAULT_SUBSAMPLE,
    tpose_threshold: float = DEFAULT_TPOSE_THRESHOLD,
    progress: ProgressSink = NULL_PROGRESS,
    lock_timeout: float | None = 60.0,
) -> tuple[PoseClasses, bool]:
    """Stored classes when fitted on the current pose catalog with these ``components``, ``seed``,
    ``subsample`` and ``tpose_threshold``; else refit. Returns (classes, refitted).

    Matching all four keeps a sampled table a function of its own recorded parameters: a
    `classify-poses` run with other settings is not silently reused."""
    wanted = (components, seed, subsample, float(tpose_threshold))

    def usable(c: PoseClasses | None) -> bool:
        if c is None:
            return False
        m = c.meta
        return (
            m.get("fit_method") == FIT_METHOD
            and (
                m["components"],
                m["seed"],
                m.get("subsample_requested"),
                m.get("tpose_threshold"),
            )
            == wanted
        )

    current = load_classes(library)
    if current is not None and usable(current):
        return current, False
    with library.lock(lock_timeout, derived=True):
        current = load_classes(library)  # another process may have fitted while we waited
        if current is not None and usable(current):
            return current, False
        fitted = fit_classes(
            library,
            components=components,
            seed=seed,
            subsample=subsample,
            tpose_threshold=tpose_threshold,
            progress=progress,
        )
        return fitted, True
