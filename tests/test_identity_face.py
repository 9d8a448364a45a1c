"""Face identity Gaussians: table reading, fit accuracy, shrinkage, positive definiteness."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest

from assetkit.errors import (
    BadArgument,
    BadShape,
    EmptyFile,
    EmptySequence,
    InsufficientData,
    MissingKey,
    NonFiniteValues,
    UnknownGender,
    UnsupportedFormat,
)
from assetkit.hashing import sha256_file
from assetkit.identity.face_gaussians import fit_face_gaussians, fit_gaussian, read_face_table
from assetkit.identity.fits import fit_face_into
from assetkit.identity.store import face_path, load_face_fit
from assetkit.library import Library
from tests.conftest import make_tree
from tests.identity_fixtures import face_rows, write_face_parquet


def test_empirical_fit_by_hand():
    x = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 3.0]])
    fit = fit_gaussian(x, shrinkage="none")
    np.testing.assert_allclose(fit.mean, [1.0, 1.0])
    # Deviations (-1,-1), (1,-1), (0,2): sums of products / (N - 1).
    np.testing.assert_allclose(fit.covariance, [[1.0, 0.0], [0.0, 3.0]])
    assert (fit.method, fit.shrinkage, fit.jitter) == ("empirical", 0.0, 0.0)
    assert fit.min_eigenvalue == pytest.approx(1.0) and fit.condition_number == pytest.approx(3.0)


def test_large_table_reproduces_mean_and_covariance():
    rng = np.random.default_rng(1)
    d = 5
    a = rng.normal(size=(d, d))
    cov = a @ a.T + 0.5 * np.eye(d)
    mean = rng.normal(size=d)
    x = rng.multivariate_normal(mean, cov, size=40_000)
    fit = fit_gaussian(x)  # N = 8000·D: no shrinkage under "auto"
    assert fit.method == "empirical"
    np.testing.assert_allclose(fit.mean, mean, atol=4 * np.sqrt(np.diag(cov).max() / 40_000))
    np.testing.assert_allclose(fit.covariance, cov, atol=0.05 * np.abs(cov).max())
    np.testing.assert_allclose(fit.covariance, np.cov(x, rowvar=False))


def test_shrinkage_keeps_260_dims_from_100_rows_positive_definite():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(100, 260)) * np.linspace(2.0, 0.1, 260)
    fit = fit_gaussian(x)
    assert fit.method == "ledoit-wolf" and 0.0 < fit.shrinkage < 1.0
    assert fit.jitter == 0.0 and fit.min_eigenvalue > 0
    np.linalg.cholesky(fit.covariance)  # would raise if not positive definite
    assert np.linalg.eigvalsh(fit.covariance).min() > 0
    # The documented estimate: (1 - δ)·S + δ·(tr S / D)·I with S the ML covariance.
    s = np.cov(x, rowvar=False, ddof=0)
    expected = (1 - fit.shrinkage) * s + fit.shrinkage * np.trace(s) / 260 * np.eye(260)
    np.testing.assert_allclose(fit.covariance, expected, atol=1e-12)
    from sklearn.covariance import LedoitWolf

    assert fit.shrinkage == pytest.approx(LedoitWolf().fit(x).shrinkage_)


def test_unshrunk_singular_covariance_gets_recorded_jitter():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(10, 30))  # rank 9 < 30: the sample covariance is singular
    fit = fit_gaussian(x, shrinkage="none")
    assert fit.method == "empirical" and fit.jitter > 0
    np.linalg.cholesky(fit.covariance)


def test_constant_rows_and_bad_choices():
    with pytest.raises(InsufficientData, match="zero variance"):
        fit_gaussian(np.ones((5, 3)), shrinkage="none")
    with pytest.raises(InsufficientData, match="at least 2 rows"):
        fit_gaussian(np.ones((1, 3)))
    with pytest.raises(BadArgument, match="auto, ledoit-wolf, none"):
        fit_gaussian(np.ones((5, 3)), shrinkage="oas")


def test_per_gender_and_combined_fits(tmp_path):
    x, labels = face_rows(300, 200, 4, n_other=50)
    labels[-1] = " Unspecified "  # labels are case- and space-insensitive
    path = write_face_parquet(tmp_path / "faces.parquet", x, labels, {"id": pa.array([str(i) for i in range(550)])})
    table = read_face_table(path)
    assert (table.rows, table.dims, table.columns) == (550, 4, ("c000", "c001", "c002", "c003"))
    fits = fit_face_gaussians(table)
    np.testing.assert_allclose(fits.fits["male"].mean, x[:300].mean(0))
    np.testing.assert_allclose(fits.fits["female"].mean, x[300:500].mean(0))
    # Other labels count towards the combined fit only.
    np.testing.assert_allclose(fits.fits["combined"].mean, x.mean(0))
    assert fits.fits["combined"].rows == 550
    assert fits.table["label_counts"] == {"female": 200, "male": 300, "neutral": 49, "unspecified": 1}
    assert fits.table["sha256"] == sha256_file(path)
    assert fits.fits["male"].mean[0] > 0.5 > -0.5 > fits.fits["female"].mean[0]


def test_csv_npz_and_list_column_tables_agree(tmp_path):
    import pyarrow.parquet as pq

    x, labels = face_rows(20, 20, 3)
    header = "gender,a,b,c\n"
    lines = "".join(f"{g},{float(r[0])!r},{float(r[1])!r},{float(r[2])!r}\n" for g, r in zip(labels, x, strict=True))
    make_tree(tmp_path, {"t.csv": header + lines, "t.npz": {"coefficients": x, "gender": np.array(labels)}})
    pq.write_table(
        pa.table({"gender": labels, "coeffs": pa.FixedSizeListArray.from_arrays(pa.array(x.reshape(-1)), 3)}),
        str(tmp_path / "t.parquet"),
    )
    for name in ("t.csv", "t.npz", "t.parquet"):
        t = read_face_table(tmp_path / name)
        np.testing.assert_array_equal(t.coefficients, x)
        assert list(t.genders) == labels


@pytest.mark.parametrize(
    "case,error,pattern",
    [
        ("string column", BadShape, "column 'name' is string, not numbers"),
        ("unknown label", UnknownGender, "'mael' at row 3"),
        ("null label", UnknownGender, "'' at row 0"),
        ("no gender", MissingKey, "no 'gender' column"),
        ("nan", NonFiniteValues, "first at row 2"),
        ("null value", NonFiniteValues, "column 'c001' has 1 missing value"),
        ("no rows", EmptySequence, "no rows"),
        ("one female", InsufficientData, "1 female row"),
    ],
)
def test_bad_tables(tmp_path, case, error, pattern):
    x, labels = face_rows(5, 5, 3)
    extra = None
    if case == "string column":
        extra = {"name": pa.array(["x"] * 10)}
    elif case == "unknown label":
        labels[3] = "mael"
    elif case == "null label":
        labels[0] = None
    elif case == "nan":
        x[2, 1] = np.nan
    elif case == "one female":
        labels = ["male"] * 9 + ["female"]
    elif case == "no rows":
        x, labels = x[:0], []
    path = tmp_path / "faces.parquet"
    if case == "no gender":
        import pyarrow.parquet as pq

        pq.write_table(pa.table({"c0": x[:, 0]}), str(path))
    elif case == "null value":
        import pyarrow.parquet as pq

        pq.write_table(
            pa.table({"gender": labels, "c000": x[:, 0], "c001": pa.array([1.0, None] + [0.0] * 8)}), str(path)
        )
    else:
        write_face_parquet(path, x, pa.array(labels, pa.string()), extra)
    with pytest.raises(error, match=pattern) as exc:
        fit_face_gaussians(read_face_table(path))
    assert exc.value.path == str(path)


def test_unreadable_and_unsupported_tables(tmp_path):
    make_tree(
        tmp_path,
        {
            "e.parquet": b"",
            "t.txt": "gender,a\nmale,1\n",
            "bad.csv": "gender,a\nmale,1,2,3\n",
            "o.npz": {"coefficients": np.array([["a"]]), "gender": np.array(["male"])},
            "k.npz": {"values": np.zeros((2, 2))},
        },
    )
    with pytest.raises(EmptyFile):
        read_face_table(tmp_path / "e.parquet")
    with pytest.raises(UnsupportedFormat):
        read_face_table(tmp_path / "t.txt")
    with pytest.raises(Exception, match="bad.csv"):
        read_face_table(tmp_path / "bad.csv")
    with pytest.raises(BadShape, match="expected numbers"):
        read_face_table(tmp_path / "o.npz")
    with pytest.raises(MissingKey, match="'coefficients'"):
        read_face_table(tmp_path / "k.npz")


def test_fit_face_into_library_round_trip_and_nothing_written_on_failure(tmp_path):
    x, labels = face_rows(30, 30, 6)
    lib = Library(tmp_path / "lib")
    stored = fit_face_into(lib, write_face_parquet(tmp_path / "f.parquet", x, labels))
    loaded = load_face_fit(lib)
    assert loaded.fit_hash == stored.fit_hash
    for k in ("male", "female", "combined"):
        np.testing.assert_array_equal(loaded.fit.fits[k].covariance, stored.fit.fits[k].covariance)
        assert loaded.fit.fits[k].report() == stored.fit.fits[k].report()
    before = face_path(lib).read_bytes()
    labels[0] = "robot"
    with pytest.raises(UnknownGender):
        fit_face_into(lib, write_face_parquet(tmp_path / "g.parquet", x, labels))
    assert face_path(lib).read_bytes() == before
    with pytest.raises(UnknownGender):
        fit_face_into(Library(tmp_path / "other"), tmp_path / "g.parquet")
    assert not (tmp_path / "other").exists()
