"""Read inputs → fit → store in the library, under its write lock: what ``identity fit-*`` run.

With no input files, the embedded default library's own synthetic sources are used
(``<library>/sources/identity/``, written by :mod:`assetkit.default_library.identity`); other
libraries must be given their model files and face table explicitly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import BadArgument
from ..library import Library
from .body_transfer import ERROR_SAMPLES, ERROR_SEED, BodyTransferFit, fit_body_transfer
from .face_gaussians import FaceGaussians, fit_face_gaussians, read_face_table
from .smplh_model import read_shape_model
from .store import Stored, save_body_fit, save_face_fit

EMBEDDED = Path("sources") / "identity"
MODEL_FILES = {"male": "smplh_male.npz", "female": "smplh_female.npz", "neutral": "smplh_neutral.npz"}
FACE_TABLE = "face_identities.parquet"


def embedded_model_files(library: Library) -> dict[str, Path]:
    """The synthetic SMPL-H model files of the embedded default library."""
    folder = library.root / EMBEDDED
    files = {g: folder / name for g, name in MODEL_FILES.items()}
    if not all(p.is_file() for p in files.values()):
        raise BadArgument(
            "no model files given, and this library has no embedded synthetic models (only the "
            "embedded default library has); pass --male, --female and --neutral"
        )
    return files


def embedded_face_table(library: Library) -> Path:
    """The synthetic face identity table of the embedded default library."""
    path = library.root / EMBEDDED / FACE_TABLE
    if not path.is_file():
        raise BadArgument(
            "no face table given, and this library has no embedded synthetic face table (only the "
            "embedded default library has); pass TABLE"
        )
    return path


def fit_body_into(
    library: Library,
    files: dict[str, str | Path | None] | None = None,
    *,
    samples: int = ERROR_SAMPLES,
    seed: int = ERROR_SEED,
    lock_timeout: float | None = 60.0,
) -> Stored[BodyTransferFit]:
    """Fit gendered → neutral transfer from ``files`` (male/female/neutral → path) and store it.

    Every file is read and validated, and the fit made, before anything is written.
    """
    given: dict[str, str | Path] = {g: p for g, p in (files or {}).items() if p is not None}
    if not given:
        given = dict(embedded_model_files(library))
    missing = [g for g in MODEL_FILES if g not in given]
    if missing:
        raise BadArgument(f"missing --{' --'.join(missing)}: fit-body needs all of --male, --female, --neutral")
    models = {g: read_shape_model(given[g]) for g in MODEL_FILES}
    fit = fit_body_transfer(models, samples=samples, seed=seed)
    with library.lock(timeout=lock_timeout):
        return save_body_fit(library, fit)


def fit_face_into(
    library: Library, table: str | Path | None = None, *, shrinkage: str = "auto", lock_timeout: float | None = 60.0
) -> Stored[FaceGaussians]:
    """Fit the face identity Gaussians from ``table`` and store them."""
    path = embedded_face_table(library) if table is None else Path(table)
    fit = fit_face_gaussians(read_face_table(path), shrinkage=shrinkage)
    with library.lock(timeout=lock_timeout):
        return save_face_fit(library, fit)


def betas_from_file(path: str | Path) -> tuple[np.ndarray, str | None]:
    """Betas (K,) and gender (or None) of an AMASS/MoSh file: ``shape.npz``, ``*_stagei.npz``,
    ``*_poses.npz``, ``*_stageii.npz`` or a stage-II pickle (read by :mod:`assetkit.poses.readers`)."""
    from ..budgets import MAX_SOURCE_BYTES
    from ..errors import MissingKey
    from ..poses.readers import read_source
    from ..safe_io import read_regular_bytes

    path = Path(path)
    data = read_regular_bytes(path, MAX_SOURCE_BYTES, "subject file")  # regular files only, bounded
    record = read_source(path, data, source_fps=30.0)  # the rate is irrelevant here
    betas = getattr(record, "betas", None)
    if betas is None or np.asarray(betas).size == 0:
        raise MissingKey("holds no betas (expected an AMASS/MoSh subject shape or motion file)", path=path)
    return np.asarray(betas, dtype=np.float64).reshape(-1), getattr(record, "gender", None)


def trim_betas(betas, k: int) -> tuple[np.ndarray, str | None]:
    """Betas (..., m) cut to a model's ``k`` shape components when the extra ones are all zero.

    MoSh stores 300 betas of which the fitted model uses 16 (the rest exactly 0): those are
    truncated, with a note saying so. Non-zero extras would be silently lost, so they are an
    error (:class:`BadShape`) naming how many and the largest. Returns ``(betas, note | None)``.
    """
    from ..errors import BadShape

    betas = np.asarray(betas, dtype=np.float64)
    if betas.ndim == 0 or betas.shape[-1] <= k:
        return betas, None
    extra = betas[..., k:]
    nonzero = np.flatnonzero(np.any(extra != 0, axis=tuple(range(extra.ndim - 1))))
    m = betas.shape[-1]
    if nonzero.size:
        raise BadShape(
            f"{m} betas given but the model has {k} shape components, and {nonzero.size} of betas "
            f"{k + 1}..{m} are not zero (first: beta {k + 1 + int(nonzero[0])}, largest |value| "
            f"{float(np.nanmax(np.abs(extra))):.3g}); refusing to drop them"
        )
    return betas[..., :k], f"{m} betas truncated to the model's {k}: betas {k + 1}..{m} are all zero"


def betas_length_note(library: Library, gender: str, betas) -> str | None:
    """What :func:`to_neutral_betas` does to a vector longer than the model takes (None: nothing)."""
    from .body_transfer import BodyTransferFit
    from .store import load_body_fit

    fit = load_body_fit(library).fit
    assert isinstance(fit, BodyTransferFit)
    g = str(gender).strip().lower()
    k = fit.genders[g].matrix.shape[0] if g in fit.genders else fit.neutral_betas
    return trim_betas(betas, k)[1]


def to_neutral_betas(library: Library, gender: str, betas) -> np.ndarray:
    """Gendered betas (..., k) → neutral betas (..., K_n) with the library's body transfer fit.

    ``gender`` ``neutral`` passes the betas through (zero-padded to K_n): they are already in
    the neutral model's space. Betas beyond the model's count are dropped when zero and refused
    otherwise (:func:`trim_betas`).
    """
    from ..errors import BadShape, NonFiniteValues, UnknownGender
    from .body_transfer import BodyTransferFit, transfer_betas
    from .store import load_body_fit

    g = str(gender).strip().lower()
    if g not in ("male", "female", "neutral"):
        raise UnknownGender(f"gender {gender!r}: expected one of male, female, neutral")
    fit = load_body_fit(library).fit
    assert isinstance(fit, BodyTransferFit)
    if g != "neutral":
        t = fit.genders[g]
        return transfer_betas(t.offset, t.matrix, trim_betas(betas, t.matrix.shape[0])[0])
    betas = trim_betas(betas, fit.neutral_betas)[0]
    k_n = fit.neutral_betas
    if betas.ndim == 0 or betas.shape[-1] > k_n:
        raise BadShape(f"neutral betas must be a vector of at most {k_n} values, got shape {betas.shape}")
    if not np.isfinite(betas).all():
        raise NonFiniteValues("betas hold NaN or Inf")
    pad = [(0, 0)] * (betas.ndim - 1) + [(0, k_n - betas.shape[-1])]
    return np.pad(betas, pad)
