"""Arrow arrays built from buffers (assetkit.arrow_arrays) equal pa.array's, and the pose
sampler gets through a table without importing pandas."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from hypothesis import given
from hypothesis import strategies as st

from assetkit.arrow_arrays import from_numpy, strings, take


@pytest.mark.parametrize("dtype", ["<f4", "<f8", "<i4", "<i8", "|i1", "|u1", ">f8", ">i4"])
def test_numeric_equals_pa_array(dtype):
    values = (np.random.default_rng(0).normal(size=37) * 100).astype(dtype)
    got = from_numpy(values)
    want = pa.array(values.astype(values.dtype.newbyteorder("=")))
    assert got.type == want.type and got.equals(want)


@given(st.lists(st.booleans(), max_size=70))
def test_bools_pack_lsb_first(bits):
    got = from_numpy(np.array(bits, dtype=bool))
    assert got.type == pa.bool_() and got.to_pylist() == bits


def test_strided_input_is_copied_in_order():
    grid = np.arange(30, dtype=np.float32).reshape(5, 6)
    assert from_numpy(grid[:, 2]).to_pylist() == [2.0, 8.0, 14.0, 20.0, 26.0]


@given(st.lists(st.text(max_size=12), max_size=40))
def test_strings_equal_pa_array(values):
    got = strings(values)
    assert got.type == pa.string() and got.equals(pa.array(values, type=pa.string()))


def test_take_with_numpy_indices():
    assert take(strings(["a", "bb", "ccc"]), np.array([2, 0, 2])).to_pylist() == ["ccc", "a", "ccc"]


def test_pose_table_without_pandas(tmp_path):
    """pyarrow imports pandas (0.3-1 s) on pa.array / pa.scalar / pc.cast: the sampler uses none."""
    from assetkit.poses.classify import ensure_classes
    from tests.sampling_fixtures import build_library

    lib = build_library(tmp_path / "lib")
    ensure_classes(lib, components=6)  # the fit (scikit-learn) is not the sampler's path
    code = (
        "import sys; from pathlib import Path; from assetkit.library import Library; "
        "from assetkit.poses.sample import PoseSampleParams, sample_poses; "
        f"sample_poses(Library(Path({str(lib.root)!r})), PoseSampleParams(n=500, components=6, hand_splice_prob=0.5), "
        f"{str(tmp_path / 't.parquet')!r}); print('pandas' in sys.modules)"
    )
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root, check=True)
    assert out.stdout.strip() == "False", out.stderr
