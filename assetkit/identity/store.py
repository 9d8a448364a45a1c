"""Identity fits on disk: ``<library>/data/identity/{body_transfer,face_gaussians}.npz``.

Each file is an npz (read back with ``allow_pickle=False``) of float64 arrays plus a ``meta``
member: a 0-d unicode string holding sorted JSON with ``kind``, ``schema_version``
(:data:`assetkit.schema.IDENTITY_FIT_SCHEMA_VERSION`), the inputs' names and sha256, the fit
report (residuals, transfer error, shrinkage) and ``fit_hash``.

- ``body_transfer.npz``: ``offset_<g>`` (K_n,), ``matrix_<g>`` (K_g, K_n) for g in male, female.
- ``face_gaussians.npz``: ``mean_<k>`` (D,), ``covariance_<k>`` (D, D) for k in male, female,
  combined.

``fit_hash`` is a sha256 over the arrays' dtype, shape and bytes and the rest of ``meta``, so it
names the fit's content, not the file; the npz itself is also byte-stable (fixed zip
timestamps, sorted members). Files are replaced atomically; the caller holds the library lock.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Generic, TypeVar

import numpy as np

from ..atomic import atomic_write_bytes
from ..errors import LibraryError, UnreadableFile
from ..library import Library
from ..schema import IDENTITY_FIT_READABLE, IDENTITY_FIT_SCHEMA_VERSION, check_version
from ..tables import dumps_stable
from . import paths
from .body_transfer import GENDERED, BodyTransferFit, GenderTransfer
from .face_gaussians import COMBINED, GENDER_FITS, FaceGaussians, GaussianFit

DOMAIN = paths.NAME
BODY_FILE = Path(paths.BODY_FIT).name
FACE_FILE = Path(paths.FACE_FIT).name
FACE_KEYS = (*GENDER_FITS, COMBINED)
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # the earliest zip date: no wall clock in the bytes


FitT = TypeVar("FitT", BodyTransferFit, FaceGaussians)


@dataclass(frozen=True)
class Stored(Generic[FitT]):
    """A fit read back from the library, with its content hash and file path."""

    fit: FitT
    fit_hash: str
    path: Path
    meta: dict


def identity_dir(library: Library) -> Path:
    return library.path(paths.DATA)


def body_path(library: Library) -> Path:
    return library.path(paths.BODY_FIT)


def face_path(library: Library) -> Path:
    return library.path(paths.FACE_FIT)


# --- writing ---------------------------------------------------------------------------------
def save_body_fit(library: Library, fit: BodyTransferFit) -> Stored:
    """Write ``body_transfer.npz`` atomically (call under ``library.lock()``)."""
    arrays = {}
    for g in GENDERED:
        arrays[f"offset_{g}"] = fit.genders[g].offset
        arrays[f"matrix_{g}"] = fit.genders[g].matrix
    meta = {"kind": "body_transfer", **fit.report()}
    return _save(body_path(library), arrays, meta, fit)


def save_face_fit(library: Library, fit: FaceGaussians) -> Stored:
    """Write ``face_gaussians.npz`` atomically (call under ``library.lock()``)."""
    arrays = {}
    for k in FACE_KEYS:
        arrays[f"mean_{k}"] = fit.fits[k].mean
        arrays[f"covariance_{k}"] = fit.fits[k].covariance
    meta = {"kind": "face_gaussians", **fit.report()}
    return _save(face_path(library), arrays, meta, fit)


def _save(path: Path, arrays: dict[str, np.ndarray], meta: dict, fit) -> Stored:
    arrays = {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in arrays.items()}
    meta = {**meta, "schema_version": IDENTITY_FIT_SCHEMA_VERSION}
    meta["fit_hash"] = fit_hash(arrays, meta)
    # Round-trip through JSON so what we return equals what a reader gets.
    meta = json.loads(dumps_stable(meta))
    atomic_write_bytes(path, npz_bytes({**arrays, "meta": np.array(dumps_stable(meta))}))
    return Stored(fit, meta["fit_hash"], path, meta)


def fit_hash(arrays: dict[str, np.ndarray], meta: dict) -> str:
    """``sha256:`` over sorted arrays (name, dtype, shape, bytes) and ``meta`` minus ``fit_hash``."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    h.update(dumps_stable({k: v for k, v in meta.items() if k != "fit_hash"}).encode())
    return "sha256:" + h.hexdigest()


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """A deflated npz of ``arrays`` with sorted members and fixed zip dates: same arrays, same bytes."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for name in sorted(arrays):
            member = io.BytesIO()
            np.lib.format.write_array(member, arrays[name], allow_pickle=False)
            info = zipfile.ZipInfo(name + ".npy", date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, member.getvalue())
    return buf.getvalue()


# --- reading ---------------------------------------------------------------------------------
def load_body_fit(library: Library) -> Stored[BodyTransferFit]:
    """The library's body transfer fit; :class:`LibraryError` if absent or unreadable."""
    path = body_path(library)
    arrays, meta = _load(path, "body_transfer", "assetkit identity fit-body")
    genders = {}
    for g in GENDERED:
        rep = meta["genders"][g]
        genders[g] = GenderTransfer(
            g, arrays[f"offset_{g}"], arrays[f"matrix_{g}"], rep["residuals"], rep["transfer_error"]
        )
    fit = BodyTransferFit(
        int(meta["neutral_betas"]), genders, meta["inputs"], int(meta["error_samples"]), int(meta["error_seed"])
    )
    return Stored(fit, meta["fit_hash"], path, meta)


def load_face_fit(library: Library) -> Stored[FaceGaussians]:
    """The library's face Gaussians; :class:`LibraryError` if absent or unreadable."""
    path = face_path(library)
    arrays, meta = _load(path, "face_gaussians", "assetkit identity fit-face")
    fits = {}
    for k in FACE_KEYS:
        rep = meta["fits"][k]
        fits[k] = GaussianFit(
            int(rep["rows"]),
            arrays[f"mean_{k}"],
            arrays[f"covariance_{k}"],
            rep["method"],
            float(rep["shrinkage"]),
            float(rep["jitter"]),
            float(rep["min_eigenvalue"]),
            float(rep["condition_number"]),
        )
    fit = FaceGaussians(int(meta["dims"]), fits, meta["table"], meta["shrinkage_mode"])
    return Stored(fit, meta["fit_hash"], path, meta)


def read_catalog(library: Library) -> dict:
    """The identity "catalog": its stored fits, ``{"body": Stored | None, "face": Stored | None}``."""
    return {
        "body": load_body_fit(library) if library.path(paths.BODY_FIT).is_file() else None,
        "face": load_face_fit(library) if library.path(paths.FACE_FIT).is_file() else None,
    }


def _load(path: Path, kind: str, how: str) -> tuple[dict[str, np.ndarray], dict]:
    if not path.is_file():
        raise LibraryError(f"the library has no {kind} fit yet; run `{how}` first", path=path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
        meta = json.loads(str(arrays.pop("meta")))
    except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise UnreadableFile(f"unreadable {kind} fit ({exc}); re-run `{how}`", path=path) from None
    check_version(meta.get("schema_version"), IDENTITY_FIT_READABLE, f"{kind} fit", path=str(path))
    if meta.get("kind") != kind:
        raise UnreadableFile(f"holds a {meta.get('kind')!r} fit, expected {kind!r}", path=path)
    if fit_hash(arrays, meta) != meta.get("fit_hash"):
        raise UnreadableFile(
            f"{kind} fit does not match its recorded fit_hash (modified or corrupt); re-run `{how}`", path=path
        )
    return arrays, meta
