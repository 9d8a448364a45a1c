"""Face identity Gaussians: mean and full covariance per gender and for everyone.

Input is a table of face identity coefficients, N rows × D columns, one gender label per row
(the training identities of a face model). Formats, recognised by content:

- Parquet or CSV: a ``gender`` column, an optional ``id`` column (ignored), and either D
  numeric columns (in table order) or one numeric list column of width D.
- npz: ``coefficients`` (N, D) numbers and ``gender`` (N,) strings.

Labels (case-insensitive): ``male`` and ``female`` feed their own fit and the combined one;
:data:`OTHER_LABELS` (``neutral``, ``other``, ...) count only towards the combined fit; any
other label is an error, since a typo would silently move identities out of a gender's fit.

Covariance: the unbiased sample covariance when N is large next to D (N ≥ 10·D), otherwise
scikit-learn's Ledoit–Wolf estimate ``(1 − δ)·S + δ·(tr S / D)·I`` (Ledoit & Wolf 2004, with
S the maximum-likelihood covariance), which is positive definite for any δ > 0. Either way the
result is checked and, if its smallest eigenvalue is not clearly positive, lifted by a
recorded ``jitter·I`` so Cholesky sampling never fails.
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..budgets import MAX_SOURCE_BYTES, check_zip_claims
from ..errors import (
    BadArgument,
    BadShape,
    EmptySequence,
    InsufficientData,
    MissingKey,
    NonFiniteValues,
    NotAFile,
    UnknownGender,
    UnreadableFile,
    UnsupportedFormat,
)
from ..hashing import sha256_bytes
from ..safe_io import read_regular_bytes

GENDER_FITS = ("male", "female")
COMBINED = "combined"
OTHER_LABELS = frozenset({"neutral", "other", "unknown", "unspecified", "nonbinary", "non-binary"})
ID_COLUMN = "id"
MIN_ROWS = 2  # a covariance needs two rows; Ledoit-Wolf then keeps it positive definite
SHRINK_BELOW_RATIO = 10.0  # "auto": shrink unless N >= 10·D
SHRINKAGE_METHODS = ("auto", "ledoit-wolf", "none")
# Eigenvalues below this fraction of the mean variance count as "not clearly positive".
PD_FLOOR = 1e-9


@dataclass(frozen=True)
class FaceTable:
    """A validated face identity table: ``coefficients`` (N, D) float64, ``genders`` (N,) str."""

    path: str
    name: str
    sha256: str
    coefficients: np.ndarray
    genders: np.ndarray
    columns: tuple[str, ...]

    @property
    def rows(self) -> int:
        return int(self.coefficients.shape[0])

    @property
    def dims(self) -> int:
        return int(self.coefficients.shape[1])


@dataclass(frozen=True)
class GaussianFit:
    """One multivariate Gaussian: ``mean`` (D,), ``covariance`` (D, D), positive definite.

    ``method`` ``"empirical"`` or ``"ledoit-wolf"``; ``shrinkage`` δ in [0, 1] (0 when not
    shrunk); ``jitter`` the multiple of I added to make it positive definite (usually 0);
    ``min_eigenvalue`` and ``condition_number`` of the final covariance.
    """

    rows: int
    mean: np.ndarray
    covariance: np.ndarray
    method: str
    shrinkage: float
    jitter: float
    min_eigenvalue: float
    condition_number: float

    def report(self) -> dict:
        return {
            "rows": self.rows,
            "method": self.method,
            "shrinkage": self.shrinkage,
            "jitter": self.jitter,
            "min_eigenvalue": self.min_eigenvalue,
            "condition_number": self.condition_number,
        }


@dataclass(frozen=True)
class FaceGaussians:
    """Fits for ``male``, ``female`` and ``combined`` (every row) over D coefficients."""

    dims: int
    fits: dict[str, GaussianFit]
    table: dict  # {"name", "sha256", "rows", "dims", "label_counts"}
    shrinkage_mode: str

    def report(self) -> dict:
        return {
            "dims": self.dims,
            "table": self.table,
            "shrinkage_mode": self.shrinkage_mode,
            "fits": {k: f.report() for k, f in self.fits.items()},
        }


# --- reading ---------------------------------------------------------------------------------
def read_face_table(path: str | Path) -> FaceTable:
    """Read and validate a face identity table (Parquet, CSV or npz)."""
    path = Path(path)
    p = str(path)
    if not path.exists():
        raise UnreadableFile("face identity table does not exist", path=p)
    if not path.is_file():
        raise NotAFile("is not a regular file (expected a Parquet, CSV or npz table)", path=p)
    data = read_regular_bytes(path, MAX_SOURCE_BYTES, "face identity table")  # FIFOs/devices refused, bounded
    if data[:4] in (b"PK\x03\x04", b"PK\x05\x06"):
        coeffs, labels, columns = _from_npz(data, p)
    elif data[:4] == b"PAR1":
        coeffs, labels, columns = _from_arrow(_read_parquet(data, p), p)
    elif path.suffix.lower() == ".csv":
        coeffs, labels, columns = _from_arrow(_read_csv(data, p), p)
    else:
        raise UnsupportedFormat("not a face identity table: expected Parquet, CSV (.csv) or npz", path=p)
    if coeffs.shape[0] == 0:
        raise EmptySequence("face identity table has no rows", path=p)
    if coeffs.shape[1] == 0:
        raise BadShape("face identity table has no coefficient columns", path=p)
    bad = ~np.isfinite(coeffs).all(axis=1)
    if bad.any():
        raise NonFiniteValues(
            f"coefficients hold NaN, Inf or missing values in {int(bad.sum())} row(s), "
            f"first at row {int(np.flatnonzero(bad)[0])}",
            path=p,
        )
    genders = _normalise_labels(labels, p)
    return FaceTable(p, path.name, sha256_bytes(data), coeffs, genders, columns)


def _read_parquet(data: bytes, p: str):
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_table(pa.BufferReader(data))
    except (pa.ArrowException, OSError) as exc:
        raise UnreadableFile(f"not a readable Parquet file ({exc})", path=p) from None


def _read_csv(data: bytes, p: str):
    import pyarrow as pa
    import pyarrow.csv as pcsv

    try:
        return pcsv.read_csv(pa.BufferReader(data))
    except (pa.ArrowException, OSError) as exc:
        raise UnreadableFile(f"not a readable CSV file ({exc})", path=p) from None


def _from_arrow(table, p: str) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    import pyarrow as pa

    by_lower = {name.lower(): name for name in table.column_names}
    if "gender" not in by_lower:
        raise MissingKey(f"no 'gender' column (has: {', '.join(table.column_names) or 'nothing'})", path=p)
    gender_col = by_lower["gender"]
    value_cols = [c for c in table.column_names if c not in (gender_col, by_lower.get(ID_COLUMN))]
    if not value_cols:
        raise BadShape("face identity table has no coefficient columns", path=p)
    labels = np.array([("" if v is None else str(v)) for v in table.column(gender_col).to_pylist()], dtype=object)
    types = {c: table.schema.field(c).type for c in value_cols}
    lists = [
        c
        for c, t in types.items()
        if pa.types.is_list(t) or pa.types.is_fixed_size_list(t) or pa.types.is_large_list(t)
    ]
    if lists:
        if len(value_cols) != 1:
            raise BadShape(
                f"list column {lists[0]!r} must be the only coefficient column "
                f"(found also {', '.join(c for c in value_cols if c != lists[0])})",
                path=p,
            )
        return _from_list_column(table.column(lists[0]), lists[0], p), labels, (lists[0],)
    for c, t in types.items():
        if not (pa.types.is_integer(t) or pa.types.is_floating(t)):
            raise BadShape(
                f"column {c!r} is {t}, not numbers; a face identity table holds a 'gender' column, "
                f"an optional '{ID_COLUMN}' column and numeric coefficient columns only",
                path=p,
            )
    cols = []
    for c in value_cols:
        col = table.column(c)
        if col.null_count:
            first = int(np.flatnonzero(np.asarray(col.is_null()))[0])
            raise NonFiniteValues(f"column {c!r} has {col.null_count} missing value(s), first at row {first}", path=p)
        cols.append(col.to_numpy().astype(np.float64))
    return np.column_stack(cols), labels, tuple(value_cols)


def _from_list_column(col, name: str, p: str) -> np.ndarray:
    import pyarrow as pa

    col = col.combine_chunks()
    value_type = col.type.value_type
    if not (pa.types.is_integer(value_type) or pa.types.is_floating(value_type)):
        raise BadShape(f"list column {name!r} holds {value_type}, not numbers", path=p)
    if col.null_count:
        raise NonFiniteValues(f"list column {name!r} has {col.null_count} missing row(s)", path=p)
    lengths = np.asarray(col.value_lengths())
    if lengths.size and (lengths != lengths[0]).any():
        raise BadShape(
            f"list column {name!r} has rows of different lengths ({int(lengths.min())} to {int(lengths.max())})", path=p
        )
    flat = col.flatten()
    if flat.null_count:
        raise NonFiniteValues(f"list column {name!r} has missing values inside rows", path=p)
    width = int(lengths[0]) if lengths.size else 0
    return flat.to_numpy().astype(np.float64).reshape(len(col), width)


def _from_npz(data: bytes, p: str) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    try:
        npz = np.load(io.BytesIO(data), allow_pickle=False)
        check_zip_claims(npz.zip.infolist(), len(data), p)  # a zip bomb is refused before inflating
        members = set(npz.files)
        for key in ("coefficients", "gender"):
            if key not in members:
                raise MissingKey(f"missing key {key!r} (has: {', '.join(sorted(members)) or 'nothing'})", path=p)
        coeffs = npz["coefficients"]
        labels = npz["gender"]
    except ValueError as exc:
        if "allow_pickle" in str(exc):
            raise UnreadableFile("npz holds object arrays (pickled Python objects); refused", path=p) from None
        raise UnreadableFile(f"truncated or corrupt npz ({exc})", path=p) from None
    except (zipfile.BadZipFile, EOFError, OSError) as exc:
        raise UnreadableFile(f"truncated or corrupt npz ({exc})", path=p) from None
    if coeffs.dtype.kind not in "fiu":
        raise BadShape(f"coefficients have dtype {coeffs.dtype}, expected numbers", path=p)
    if coeffs.ndim != 2:
        raise BadShape(f"coefficients have shape {coeffs.shape}, expected (N, D)", path=p)
    if labels.dtype.kind not in "US" or labels.shape != (coeffs.shape[0],):
        raise BadShape(
            f"gender has shape {labels.shape} and dtype {labels.dtype}; expected ({coeffs.shape[0]},) "
            "strings, one per row of coefficients",
            path=p,
        )
    if labels.dtype.kind == "S":
        labels = np.char.decode(labels, "utf-8", errors="replace")
    width = coeffs.shape[1]
    return coeffs.astype(np.float64), labels.astype(object), tuple(f"c{i:03d}" for i in range(width))


def _normalise_labels(labels: np.ndarray, p: str) -> np.ndarray:
    lower = np.array([s.strip().lower() for s in labels], dtype=object)
    known = set(GENDER_FITS) | OTHER_LABELS
    bad = np.array([s not in known for s in lower], dtype=bool)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise UnknownGender(
            f"gender label {labels[first]!r} at row {first} ({int(bad.sum())} row(s) with unknown labels) is not "
            f"one of male, female or {', '.join(sorted(OTHER_LABELS))} (those count towards the combined fit only)",
            path=p,
        )
    return lower.astype(str)


# --- fitting ---------------------------------------------------------------------------------
def fit_gaussian(x: np.ndarray, shrinkage: str = "auto") -> GaussianFit:
    """Mean and positive-definite covariance of ``x`` (N, D); see the module docstring."""
    if shrinkage not in SHRINKAGE_METHODS:
        raise BadArgument(f"unknown shrinkage {shrinkage!r}; expected one of {', '.join(SHRINKAGE_METHODS)}")
    n, d = x.shape
    if n < MIN_ROWS:
        raise InsufficientData(f"a Gaussian fit needs at least {MIN_ROWS} rows, got {n}")
    mean = x.mean(axis=0)
    use_lw = shrinkage == "ledoit-wolf" or (shrinkage == "auto" and n < SHRINK_BELOW_RATIO * d)
    if use_lw:
        from sklearn.covariance import ledoit_wolf  # lazy: scikit-learn takes ~1 s to import

        cov, delta = ledoit_wolf(x)
        method, delta = "ledoit-wolf", float(delta)
    else:
        cov, method, delta = np.cov(x, rowvar=False, ddof=1).reshape(d, d), "empirical", 0.0
    cov = 0.5 * (cov + cov.T)  # exact symmetry for eigvalsh/cholesky
    scale = float(np.trace(cov)) / d
    if not scale > 0:
        raise InsufficientData(f"the {n} rows are identical: zero variance, no Gaussian to fit")
    eig = np.linalg.eigvalsh(cov)
    jitter = 0.0
    if eig[0] < PD_FLOOR * scale:
        jitter = PD_FLOOR * scale - float(eig[0])
        cov = cov + jitter * np.eye(d)
        eig = eig + jitter
    return GaussianFit(n, mean, cov, method, delta, jitter, float(eig[0]), float(eig[-1] / eig[0]))


def fit_face_gaussians(table: FaceTable, shrinkage: str = "auto") -> FaceGaussians:
    """Gaussians for male, female and combined (all rows) from a validated table."""
    fits: dict[str, GaussianFit] = {}
    for key in (*GENDER_FITS, COMBINED):
        rows = table.coefficients if key == COMBINED else table.coefficients[table.genders == key]
        if rows.shape[0] < MIN_ROWS:
            raise InsufficientData(
                f"{rows.shape[0]} {key} row(s); the {key} Gaussian needs at least {MIN_ROWS}", path=table.path
            )
        try:
            fits[key] = fit_gaussian(rows, shrinkage)
        except InsufficientData as exc:
            raise InsufficientData(f"{key} fit: {exc.message}", path=table.path) from None
    labels, counts = np.unique(table.genders, return_counts=True)
    info = {
        "name": table.name,
        "sha256": table.sha256,
        "rows": table.rows,
        "dims": table.dims,
        "label_counts": {str(k): int(v) for k, v in zip(labels, counts, strict=True)},
    }
    return FaceGaussians(table.dims, fits, info, shrinkage)


def cholesky_factors(fits: FaceGaussians) -> dict[str, np.ndarray]:
    """Lower Cholesky factor L (D, D) per fit, ``covariance = L Lᵀ``, for sampling."""
    return {k: np.linalg.cholesky(f.covariance) for k, f in fits.fits.items()}
