"""Pose classes: a Gaussian mixture over body-pose features, and which class is the T-pose.

Mocap sessions start and end in the canonical T-pose, so uniform sampling over-represents it.
We fit a GMM (scikit-learn; one initial mean at the T-pose, the others from k-means) on continuous 6D features of body joints 1..21 (root excluded),
after a PCA to ``PCA_DIMS`` dimensions (full covariances in 126 dimensions are slow to fit
and poorly conditioned on 200k frames), on a deterministic subsample. The T-pose class is the
component the canonical T-pose (zero body pose) is assigned to. Every frame then gets its
class, its T-pose probability and its interest ``m`` (mean joint angle), computed in chunks.

Stored in ``data/poses/classes/`` (one folder, replaced atomically): ``model.npz`` (PCA and
GMM parameters), ``class.npy`` (N,) int32, ``tpose_prob.npy`` (N,) float32,
``interest.npy`` (N,) float32 (radians), ``meta.json`` (pose catalog hash, parameters,
counts). Arrays follow the global frame order of :class:`~assetkit.poses.frames.FrameIndex`.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import TEMP_PREFIX, _fsync_dir
from ..errors import BadArgument, LibraryError
from ..library import Library
from ..progress import NULL_PROGRESS, ProgressSink
from . import layout as L
from .features import body_6d, mean_joint_angle, tpose_features
from .frames import FrameIndex

SCHEMA_VERSION = 1
PCA_DIMS = 16  # a T-pose cluster separates in far fewer; EM cost grows with the square
DEFAULT_COMPONENTS = 8
DEFAULT_SUBSAMPLE = 200_000
CHUNK = 1 << 16


@dataclass
class PoseClasses:
    """Per-frame classes of one pose catalog state. Arrays are (N,) in global frame order."""

    klass: np.ndarray
    tpose_prob: np.ndarray
    interest: np.ndarray
    tpose_class: int
    meta: dict

    @property
    def is_tpose(self) -> np.ndarray:
        return self.klass == self.tpose_class

    def counts(self) -> dict[str, int]:
        return {str(k): int(c) for k, c in enumerate(np.bincount(self.klass, minlength=self.meta["components"]))}


def classes_dir(library: Library) -> Path:
    return library.domain_data("poses") / "classes"


def poses_hash(library: Library) -> str:
    return library.content_hash(("poses",))


def fit_classes(
    library: Library,
    components: int = DEFAULT_COMPONENTS,
    seed: int = 0,
    subsample: int = DEFAULT_SUBSAMPLE,
    progress: ProgressSink = NULL_PROGRESS,
) -> PoseClasses:
    """Fit the GMM, classify every frame and store the result (caller holds the write lock)."""
    from sklearn.decomposition import PCA
    from sklearn.mixture import GaussianMixture

    if components < 2:
        raise BadArgument(f"--components must be at least 2, got {components}")
    if not isinstance(seed, int | np.integer) or not 0 <= seed < 2**32:
        raise BadArgument(f"--seed must be an integer in [0, 2**32), got {seed}")
    if subsample < 10 * components:
        raise BadArgument(f"--subsample must be at least 10 x components ({10 * components}), got {subsample}")
    content = poses_hash(library)
    index = FrameIndex.open(library)
    n = index.n_frames
    if n < 10 * components:
        raise BadArgument(f"{n} frames are too few to fit {components} pose classes")
    rng = np.random.default_rng(seed)
    fit_rows = np.sort(rng.choice(n, size=subsample, replace=False)) if n > subsample else np.arange(n)
    with progress.task("fit pose classes", total=3, unit="steps") as t:
        # In chunks: Rodrigues on 200k x 21 joints at once needs gigabytes of temporaries.
        x = np.concatenate(
            [body_6d(index.gather("pose", fit_rows[i : i + CHUNK])[:, L.BODY]) for i in range(0, fit_rows.size, CHUNK)]
        )
        t.advance()
        pca = PCA(n_components=min(PCA_DIMS, x.shape[1]), svd_solver="covariance_eigh").fit(x)
        z = pca.transform(x)
        t.advance()
        gmm = GaussianMixture(
            n_components=components,
            covariance_type="full",
            reg_covar=1e-4,
            max_iter=100,
            means_init=_initial_means(z, pca.transform(tpose_features()), components, seed),
            random_state=seed,
        ).fit(z)
        t.advance()
    tpose_class = int(gmm.predict(pca.transform(tpose_features()))[0])
    klass = np.empty(n, dtype=np.int32)
    tprob = np.empty(n, dtype=np.float32)
    interest = np.empty(n, dtype=np.float32)
    with progress.task("classify frames", total=n, unit="frames") as t:
        for first, rows in index.iter_column("pose", CHUNK):
            body = rows[:, L.BODY]
            proba = gmm.predict_proba(pca.transform(body_6d(body)))
            sl = slice(first, first + rows.shape[0])
            klass[sl] = np.argmax(proba, axis=1)
            tprob[sl] = proba[:, tpose_class]
            interest[sl] = mean_joint_angle(body)
            t.advance(rows.shape[0])
    meta = {
        "schema_version": SCHEMA_VERSION,
        "poses_content_hash": content,
        "components": components,
        "seed": seed,
        "subsample": int(fit_rows.size),
        "subsample_requested": int(subsample),
        "frames": n,
        "tpose_class": tpose_class,
        "pca_dims": int(pca.n_components_),
        "converged": bool(gmm.converged_),
        "iterations": int(gmm.n_iter_),
        "counts": {str(k): int(c) for k, c in enumerate(np.bincount(klass, minlength=components))},
        "tpose_share": float(np.mean(klass == tpose_class)),
    }
    model = {
        "pca_mean": pca.mean_,
        "pca_components": pca.components_,
        "weights": gmm.weights_,
        "means": gmm.means_,
        "covariances": gmm.covariances_,
    }
    _write(classes_dir(library), meta, model, klass, tprob, interest)
    return PoseClasses(klass, tprob, interest, tpose_class, meta)


def _initial_means(z: np.ndarray, tpose: np.ndarray, components: int, seed: int) -> np.ndarray:
    """k-means centres for ``components - 1`` components plus one at the canonical T-pose.

    EM from k-means++ alone often leaves a tight T-pose cluster inside a broad component (a
    local optimum); seeding one mean at the T-pose lets EM find that cluster when the data
    has one. Membership is still decided by the fitted mixture, not by a rule.
    """
    from sklearn.cluster import KMeans
    from threadpoolctl import threadpool_limits

    # KMeans' OpenMP reductions round differently with 1 or 2 threads; one thread makes the
    # fit (and every table sampled from it) the same bytes on any core count.
    with threadpool_limits(limits=1):
        km = KMeans(n_clusters=components - 1, n_init=1, random_state=seed).fit(z)
    return np.vstack([km.cluster_centers_, tpose])


def _write(folder: Path, meta: dict, model: dict, klass, tprob, interest) -> None:
    # The whole folder is replaced by one rename, so readers never see a mix of two fits.
    parent = folder.parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = parent / f"{TEMP_PREFIX}classes"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    np.savez(tmp / "model.npz", **model)
    np.save(tmp / "class.npy", klass)
    np.save(tmp / "tpose_prob.npy", tprob)
    np.save(tmp / "interest.npy", interest)
    (tmp / "meta.json").write_text(json.dumps(meta, sort_keys=True, indent=1) + "\n")
    _fsync_dir(tmp)
    old = parent / f"{TEMP_PREFIX}classes-old"
    if old.exists():
        shutil.rmtree(old)
    if folder.exists():
        os.replace(folder, old)
    os.replace(tmp, folder)
    shutil.rmtree(old, ignore_errors=True)
    _fsync_dir(parent)


def load_classes(library: Library) -> PoseClasses | None:
    """The stored classes if they were fitted on the library's current pose catalog, else None."""
    folder = classes_dir(library)
    try:
        meta = json.loads((folder / "meta.json").read_text())
    except (OSError, ValueError):
        return None
    if meta.get("schema_version") != SCHEMA_VERSION or meta.get("poses_content_hash") != poses_hash(library):
        return None
    try:
        klass = np.load(folder / "class.npy", allow_pickle=False)
        tprob = np.load(folder / "tpose_prob.npy", allow_pickle=False)
        interest = np.load(folder / "interest.npy", allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise LibraryError(f"pose classes are unreadable ({exc}); run `assetkit classify-poses`", path=folder) from None
    if not (klass.shape == tprob.shape == interest.shape == (meta["frames"],)):
        return None
    return PoseClasses(klass, tprob, interest, int(meta["tpose_class"]), meta)


def ensure_classes(
    library: Library,
    components: int = DEFAULT_COMPONENTS,
    seed: int = 0,
    subsample: int = DEFAULT_SUBSAMPLE,
    progress: ProgressSink = NULL_PROGRESS,
    lock_timeout: float | None = 60.0,
) -> tuple[PoseClasses, bool]:
    """Stored classes when fitted on the current pose catalog with these ``components``, ``seed``
    and ``subsample``; else refit. Returns (classes, refitted).

    Matching all three keeps a sampled table a function of its own recorded parameters: a
    `classify-poses` run with other settings is not silently reused."""

    def usable(c: PoseClasses | None) -> bool:
        return c is not None and (c.meta["components"], c.meta["seed"], c.meta.get("subsample_requested")) == (
            components,
            seed,
            subsample,
        )

    current = load_classes(library)
    if usable(current):
        return current, False
    with library.lock(lock_timeout, derived=True):
        current = load_classes(library)  # another process may have fitted while we waited
        if usable(current):
            return current, False
        return fit_classes(library, components=components, seed=seed, subsample=subsample, progress=progress), True
