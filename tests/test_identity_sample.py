"""Sampling identities: gender allocation, body and face draws, determinism, the table, the store."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assetkit.errors import BadArgument, LibraryError, SchemaVersionError, UnreadableFile
from assetkit.identity import sample as sample_mod
from assetkit.identity.fits import fit_body_into, fit_face_into
from assetkit.identity.sample import allocate_genders, sample_identities, write_identities
from assetkit.identity.store import body_path, load_body_fit, load_face_fit, npz_bytes
from assetkit.library import Library
from assetkit.schema import TABLE_SCHEMA_VERSIONS
from assetkit.tables import read_metadata
from tests.identity_fixtures import face_rows, planted_models, write_face_parquet, write_models

K_N, D = 6, 5


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """A library with a body transfer fit (K_n = 6; male 4, female 7 betas) and face Gaussians (D = 5)."""
    root = tmp_path_factory.mktemp("identity-lib")
    arrays, truth = planted_models(v=30, k_n=K_N, k_g={"male": 4, "female": 7}, seed=11)
    lib = Library(root / "lib")
    fit_body_into(lib, write_models(root / "models", arrays), samples=10)
    x, labels = face_rows(400, 300, D, n_other=20, seed=5)
    fit_face_into(lib, write_face_parquet(root / "faces.parquet", x, labels))
    return lib, truth


def test_allocation_by_hand():
    assert allocate_genders(300).tolist() == [100, 100, 100]
    assert allocate_genders(10).tolist() == [4, 3, 3]  # the leftover row goes to the first tie
    assert allocate_genders(7, (2, 1, 1)).tolist() == [3, 2, 2]  # quotas 3.5, 1.75, 1.75
    assert allocate_genders(5, (1, 0, 0)).tolist() == [5, 0, 0]
    assert allocate_genders(5, "0,1,1").tolist() == [0, 3, 2]
    assert allocate_genders(0).tolist() == [0, 0, 0]


@settings(max_examples=200, deadline=None)
@given(
    n=st.integers(0, 10**6),
    mix=st.lists(st.floats(0, 100, allow_nan=False), min_size=3, max_size=3).filter(lambda m: sum(m) > 1e-6),
)
def test_allocation_is_exact_as_possible(n, mix):
    counts = allocate_genders(n, mix)
    quota = n * np.asarray(mix) / sum(mix)
    assert counts.sum() == n and (counts >= 0).all()
    assert (np.abs(counts - quota) < 1 + 1e-9).all()
    assert (counts[np.asarray(mix) == 0] == 0).all()


@pytest.mark.parametrize("mix", [(1, 1), (-1, 1, 1), (0, 0, 0), "1,x,2", (1, np.nan, 1)])
def test_bad_mixes(mix):
    with pytest.raises(BadArgument, match="gender mix"):
        allocate_genders(10, mix)


def test_gender_counts_exact_and_shuffled(fitted):
    lib, _ = fitted
    t = sample_identities(lib, 301, 4)
    genders = np.array(t.column("gender").to_pylist())
    assert [int((genders == g).sum()) for g in ("male", "female", "neutral")] == [101, 100, 100]
    assert t.column("identity_id").to_pylist() == list(range(301))
    # Shuffled, not in blocks: every gender appears in the first 30 rows.
    assert set(genders[:30]) == {"male", "female", "neutral"}


def test_body_draws_follow_the_transfer(fitted):
    lib, truth = fitted
    fit = load_body_fit(lib).fit
    # body_sd = 0: each gendered row is exactly the transferred mean shape o_g; neutral rows 0.
    t = sample_identities(lib, 30, 1, body_sd=0.0)
    body = np.stack(t.column("body_betas").to_numpy(zero_copy_only=False))
    genders = np.array(t.column("gender").to_pylist())
    for g in ("male", "female"):
        np.testing.assert_allclose(
            body[genders == g], np.broadcast_to(truth[g]["o"], (10, K_N)).astype(np.float32), rtol=1e-6, atol=1e-6
        )
    assert (body[genders == "neutral"] == 0).all()
    # body_sd = 2: neutral rows ~ N(0, 4 I); male rows have covariance 4 Mᵀ M around o_male.
    n = 30_000
    t = sample_identities(lib, n, 2, body_sd=2.0)
    body = np.stack(t.column("body_betas").to_numpy(zero_copy_only=False)).astype(np.float64)
    genders = np.array(t.column("gender").to_pylist())
    neutral = body[genders == "neutral"]
    np.testing.assert_allclose(neutral.std(axis=0), 2.0, rtol=0.05)
    np.testing.assert_allclose(neutral.mean(axis=0), 0.0, atol=0.1)
    male = body[genders == "male"]
    m = fit.genders["male"].matrix
    np.testing.assert_allclose(np.cov(male, rowvar=False), 4 * m.T @ m, atol=0.1 * np.abs(4 * m.T @ m).max())
    se = np.sqrt(np.diag(4 * m.T @ m) / male.shape[0])  # standard error of each mean
    assert (np.abs(male.mean(axis=0) - truth["male"]["o"]) < 5 * se).all()


def test_face_draws_follow_each_gender_gaussian(fitted):
    lib, _ = fitted
    face = load_face_fit(lib).fit
    t = sample_identities(lib, 30_000, 3)
    x = np.stack(t.column("face_identity").to_numpy(zero_copy_only=False)).astype(np.float64)
    genders = np.array(t.column("gender").to_pylist())
    for g, key in (("male", "male"), ("female", "female"), ("neutral", "combined")):
        rows = x[genders == g]
        ref = face.fits[key]
        np.testing.assert_allclose(rows.mean(axis=0), ref.mean, atol=0.05)
        np.testing.assert_allclose(np.cov(rows, rowvar=False), ref.covariance, atol=0.08)
    # Male (+1) and female (−1) means stay apart.
    assert x[genders == "male"].mean() > 0.5 > -0.5 > x[genders == "female"].mean()


def test_same_seed_same_bytes(fitted, tmp_path):
    lib, _ = fitted
    a = write_identities(lib, tmp_path / "a.parquet", 500, seed=9)
    write_identities(lib, tmp_path / "b.parquet", 500, seed=9)
    write_identities(lib, tmp_path / "c.parquet", 500, seed=10)
    assert (tmp_path / "a.parquet").read_bytes() == (tmp_path / "b.parquet").read_bytes()
    assert (tmp_path / "a.parquet").read_bytes() != (tmp_path / "c.parquet").read_bytes()
    # The API gives the same rows as the file.
    assert pq.read_table(tmp_path / "a.parquet").equals(sample_identities(lib, 500, 9))
    assert a.counts == {"male": 167, "female": 167, "neutral": 166}
    write_identities(lib, tmp_path / "a.csv", 50, seed=9)
    write_identities(lib, tmp_path / "b.csv", 50, seed=9)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_many_batches_match_schema_and_ids(fitted, tmp_path, monkeypatch):
    lib, _ = fitted
    monkeypatch.setattr(sample_mod, "BATCH_ROWS", 64)
    write_identities(lib, tmp_path / "t.parquet", 1000, seed=1, gender_mix=(3, 1, 0))
    t = pq.read_table(tmp_path / "t.parquet")
    assert t.num_rows == 1000 and t.column("identity_id").to_pylist() == list(range(1000))
    assert t.schema.field("body_betas").type == pa.list_(pa.float32(), K_N)
    assert t.schema.field("face_identity").type == pa.list_(pa.float32(), D)
    genders = t.column("gender").to_pylist()
    assert (genders.count("male"), genders.count("female"), genders.count("neutral")) == (750, 250, 0)


def test_table_metadata(fitted, tmp_path):
    lib, _ = fitted
    write_identities(lib, tmp_path / "t.parquet", 10, seed=3, gender_mix="1,1,2", body_sd=0.5)
    meta = read_metadata(tmp_path / "t.parquet")
    body, face = load_body_fit(lib), load_face_fit(lib)
    assert meta["table"] == "identities" and meta["schema_version"] == TABLE_SCHEMA_VERSIONS["identities"]
    assert meta["seed"] == 3
    assert meta["parameters"] == {"n": 10, "gender_mix": [1.0, 1.0, 2.0], "body_sd": 0.5}
    assert meta["fits"] == {"body_transfer": body.fit_hash, "face_gaussians": face.fit_hash}
    assert meta["counts"] == {"male": 3, "female": 2, "neutral": 5}
    assert meta["library_content_hash"] == lib.content_hash()
    t = pq.read_table(tmp_path / "t.parquet")
    assert set(t.column("body_fit").to_pylist()) == {body.fit_hash}
    assert set(t.column("face_fit").to_pylist()) == {face.fit_hash}


def test_bad_arguments(fitted, tmp_path):
    lib, _ = fitted
    with pytest.raises(BadArgument, match="at least 1"):
        write_identities(lib, tmp_path / "t.parquet", 0)
    with pytest.raises(BadArgument, match="body_sd"):
        sample_identities(lib, 5, 0, body_sd=-1)
    with pytest.raises(BadArgument, match="seed"):
        sample_identities(lib, 5, -3)
    with pytest.raises(BadArgument, match="unknown table format"):
        write_identities(lib, tmp_path / "t.parquet", 5, fmt="xlsx")
    assert not (tmp_path / "t.parquet").exists()
    assert sample_identities(lib, 5, np.random.default_rng(0)).num_rows == 5


def test_library_without_fits(tmp_path):
    lib = Library(tmp_path / "empty")
    with pytest.raises(LibraryError, match="fit-body"):
        sample_identities(lib, 5)


def _rewrite_meta(path, change):
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(str(arrays["meta"]))
    change(meta, arrays)
    arrays["meta"] = np.array(json.dumps(meta))
    path.write_bytes(npz_bytes(arrays))


def test_store_detects_tampering_and_versions(tmp_path):
    arrays, _ = planted_models(v=12, k_n=3)
    lib = Library(tmp_path / "lib")
    fit_body_into(lib, write_models(tmp_path / "m", arrays), samples=5)
    _rewrite_meta(body_path(lib), lambda meta, a: a.__setitem__("offset_male", a["offset_male"] + 1))
    with pytest.raises(UnreadableFile, match="fit_hash"):
        load_body_fit(lib)
    _rewrite_meta(body_path(lib), lambda meta, a: meta.__setitem__("schema_version", 99))
    with pytest.raises(SchemaVersionError, match="schema version 99"):
        load_body_fit(lib)
    body_path(lib).write_bytes(b"not a zip")
    with pytest.raises(UnreadableFile, match="re-run"):
        load_body_fit(lib)


@settings(max_examples=30, deadline=None)
@given(
    shapes=st.lists(st.tuples(st.integers(0, 4), st.integers(1, 5)), min_size=1, max_size=4), seed=st.integers(0, 2**16)
)
def test_npz_bytes_round_trip_and_hash_stable(shapes, seed):
    import io

    from assetkit.identity.store import fit_hash

    rng = np.random.default_rng(seed)
    arrays = {f"a{i}": rng.normal(size=s) for i, s in enumerate(shapes)}
    data = npz_bytes(arrays)
    assert npz_bytes(arrays) == data  # no clock in the bytes
    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        back = {k: npz[k] for k in npz.files}
    assert back.keys() == arrays.keys()
    for k in arrays:
        np.testing.assert_array_equal(back[k], arrays[k])
    meta = {"kind": "x", "n": len(shapes)}
    assert fit_hash(back, meta) == fit_hash(arrays, meta)
    assert fit_hash(back, {**meta, "n": -1}) != fit_hash(arrays, meta)


def test_zero_rows_from_the_api(fitted):
    lib, _ = fitted
    t = sample_identities(lib, 0, 0)
    assert t.num_rows == 0 and t.schema.field("body_betas").type == pa.list_(pa.float32(), K_N)
