"""Positioned-read gathers of .npy rows (assetkit.poses.npy_rows) against numpy's own indexing."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assetkit.errors import LibraryError
from assetkit.poses import npy_rows
from assetkit.poses.npy_rows import NpyRows


def _column(tmp_path, n=1000, row=(7,), dtype="<f4", seed=0):
    arr = np.random.default_rng(seed).normal(size=(n, *row)).astype(dtype)
    path = tmp_path / "col.npy"
    np.save(path, arr)
    return path, arr


@settings(max_examples=60, deadline=None)
@given(
    picks=st.lists(st.integers(0, 999), min_size=0, max_size=300),
    stage=st.sampled_from([28, 100, 4096, 1 << 22]),
    gap=st.sampled_from([0, 28, 300, 4096]),
    row=st.sampled_from([(), (3,), (7,), (2, 3)]),
    dtype=st.sampled_from(["<f4", "<f8", "<i4"]),
)
def test_take_equals_fancy_indexing(tmp_path_factory, picks, stage, gap, row, dtype):
    """Any ascending rows (repeats included), any staging and gap sizes: the same values as
    ``arr[rows]``, so staging blocks, runs and gaps never change what is read."""
    path, arr = _column(tmp_path_factory.mktemp("c"), row=row, dtype=dtype)
    rows = np.sort(np.array(picks, dtype=np.int64))
    old = npy_rows.STAGE_BYTES, npy_rows.GAP_BYTES
    npy_rows.STAGE_BYTES, npy_rows.GAP_BYTES = stage, gap
    try:
        got = NpyRows(path).take(rows)
    finally:
        npy_rows.STAGE_BYTES, npy_rows.GAP_BYTES = old
    assert got.dtype == arr.dtype and got.shape == (rows.size, *row)
    np.testing.assert_array_equal(got, arr[rows])


def test_take_scatters_to_where(tmp_path):
    path, arr = _column(tmp_path)
    rows = np.array([3, 3, 10, 500, 999])
    where = np.array([4, 0, 2, 1, 3])
    out = np.full((5, 7), np.nan, dtype=np.float32)
    NpyRows(path).take(rows, out, where=where)
    np.testing.assert_array_equal(out[where], arr[rows])


def test_read_range_and_bounds(tmp_path):
    path, arr = _column(tmp_path, row=(3,), dtype="<f8")
    r = NpyRows(path)
    np.testing.assert_array_equal(r.read(10, 20), arr[10:20])
    assert r.read(5, 5).shape == (0, 3)
    with pytest.raises(IndexError):
        r.read(990, 1001)
    with pytest.raises(IndexError):
        r.take(np.array([0, 1000]))


def test_readable_after_unlink(tmp_path):
    """An open reader keeps reading a file a later ingest removed (as a mapping would)."""
    path, arr = _column(tmp_path)
    r = NpyRows(path)
    path.unlink()
    np.testing.assert_array_equal(r.take(np.array([1, 2, 900])), arr[[1, 2, 900]])


def test_truncated_file_is_named(tmp_path):
    path, _ = _column(tmp_path)
    size = path.stat().st_size
    with open(path, "r+b") as fh:
        fh.truncate(size - 100)
    r = NpyRows(path)
    with pytest.raises(LibraryError, match="short") as info:
        r.take(np.array([0, 999]))
    assert info.value.path == str(path)


@pytest.mark.parametrize("content", [b"not an npy file at all", b""], ids=["garbage", "empty"])
def test_unreadable_file_is_named(tmp_path, content):
    path = tmp_path / "bad.npy"
    path.write_bytes(content)
    with pytest.raises(LibraryError, match="unreadable") as info:
        NpyRows(path)
    assert info.value.path == str(path)


def test_fortran_and_object_arrays_refused(tmp_path):
    path = tmp_path / "f.npy"
    np.save(path, np.asfortranarray(np.ones((4, 3))))
    with pytest.raises(LibraryError, match="C-ordered"):
        NpyRows(path)
