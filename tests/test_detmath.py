"""assetkit.detmath: log and exp within 2 ulp of the correctly rounded value (against math),
IEEE special values, and the same bits whichever of numpy's CPU-specific loops run — checked in
subprocesses that switch numpy's AVX2 and AVX-512 loops off (``NPY_DISABLE_CPU_FEATURES``),
where numpy's own log and exp are shown to change; end to end, the ``weight`` column of
``sample-poses`` on a stored library, and the shards of ``sample`` on the embedded one, keep
their bytes."""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assetkit import detmath
from assetkit.poses.expressions import expression_probabilities
from assetkit.poses.sample import PoseSampleParams, sample_poses
from tests.sampling_fixtures import build_library

REPO = Path(__file__).resolve().parents[1]


def _ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance in units in the last place of same-signed finite float64s."""
    return np.abs(np.asarray(a, np.float64).view(np.int64) - np.asarray(b, np.float64).view(np.int64))


def test_values_by_hand():
    assert detmath.log(np.array([1.0]))[0] == 0.0
    assert detmath.exp(np.array([0.0]))[0] == 1.0
    assert _ulps(detmath.log(np.array([2.0, math.e, 10.0])), np.array([math.log(2), 1.0, math.log(10)])).max() <= 1
    assert _ulps(detmath.exp(np.array([1.0, -1.0, math.log(3)])), np.array([math.e, 1 / math.e, 3.0])).max() <= 1
    assert detmath.exp(np.array([-745.2, -800.0]))[0] == 0.0  # below the smallest subnormal
    assert detmath.exp(np.array([-745.0]))[0] == 5e-324  # the smallest subnormal
    assert detmath.exp(np.array([709.78]))[0] < np.inf and detmath.exp(np.array([709.79]))[0] == np.inf


def test_special_values_and_shapes():
    got = detmath.log(np.array([0.0, -0.0, -1.0, -np.inf, np.inf, np.nan, 5e-324]))
    assert got[:2].tolist() == [-np.inf, -np.inf] and np.isnan(got[2:4]).all() and got[4] == np.inf
    assert np.isnan(got[5]) and _ulps(got[6:], np.array([math.log(5e-324)])).max() <= 1
    got = detmath.exp(np.array([-np.inf, np.inf, np.nan, 1e300, -1e300]))
    assert got[0] == 0.0 and got[1] == np.inf and np.isnan(got[2]) and got[3] == np.inf and got[4] == 0.0
    x = np.linspace(0.5, 2.0, 12).reshape(3, 4)
    assert detmath.log(x).shape == (3, 4) and detmath.exp(x).shape == (3, 4)
    assert detmath.log(np.float64(2.0)).shape == () and detmath.log([1, 2]).dtype == np.float64
    x = np.array([0.25, 4.0])
    detmath.log(x), detmath.exp(x)
    assert x.tolist() == [0.25, 4.0]  # inputs not modified


@settings(max_examples=300, deadline=None)
@given(st.floats(min_value=5e-324, max_value=1.7976931348623157e308, allow_nan=False, allow_infinity=False))
def test_log_within_two_ulp(x):
    assert _ulps(detmath.log(np.array([x])), np.array([math.log(x)]))[0] <= 2


@settings(max_examples=300, deadline=None)
@given(st.floats(min_value=-708.3, max_value=709.78, allow_nan=False))
def test_exp_within_two_ulp_where_normal(x):
    assert _ulps(detmath.exp(np.array([x])), np.array([math.exp(x)]))[0] <= 2


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=-745.13, max_value=-708.4))
def test_exp_into_the_subnormals_within_two_steps(x):
    """Rounded twice there (the 53-bit value, then into the subnormal): at most 2 steps of the
    subnormal spacing from math.exp (1 measured against a decimal reference)."""
    assert _ulps(detmath.exp(np.array([x])), np.array([math.exp(x)]))[0] <= 2


def test_expression_powers():
    """``activation ** power`` normalised: exact paths for 0, 1 and 2, detmath's for the others."""
    act = np.array([0.0, 0.25, 0.5, 1.0, 2.0])
    for power in (0.5, 1.0, 1.7, 2.0, 3.0):
        want = act**power / np.sum(act**power)
        assert np.allclose(expression_probabilities(act, power), want, rtol=1e-14, atol=0)
        assert expression_probabilities(act, power)[0] == 0.0
    assert np.array_equal(expression_probabilities(act, 2.0), act * act / np.sum(act * act))
    assert np.array_equal(expression_probabilities(act, 0.0), np.full(5, 0.2))


def test_many_values_within_bounds():
    rng = np.random.default_rng(3)
    x = rng.integers(1, 0x7FF0000000000000, 200_000, dtype=np.int64).view(np.float64)  # all positive finites
    assert _ulps(detmath.log(x), np.array([math.log(v) for v in x])).max() <= 2
    y = rng.random(200_000) * 1400 - 700
    assert _ulps(detmath.exp(y), np.array([math.exp(v) for v in y])).max() <= 2


# --- the same bits with every numpy loop ------------------------------------------------------
_DIGESTS = """
import hashlib, json, numpy as np
from assetkit import detmath
from assetkit.poses.expressions import expression_probabilities
rng = np.random.default_rng(11)
x = np.concatenate([rng.integers(1, 0x7FF0000000000000, 300_000, dtype=np.int64).view(np.float64),
                    rng.random(300_000) * 3 + 1e-3])
y = np.concatenate([rng.random(300_000) * 1500 - 750, -rng.random(300_000) * 30])
h = lambda a: hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()
x32, y32 = np.float32(x[300_000:]), np.float32(y[300_000:])
print(json.dumps({
    "detmath": [h(detmath.log(x)), h(detmath.exp(y)), h(expression_probabilities(x[300_000:], 1.7))],
    "numpy": [h(np.log(x)), h(np.exp(y)), h(np.log(x32)), h(np.exp(y32))],
}))
"""


def _dispatch_settings() -> list[str]:
    """``NPY_DISABLE_CPU_FEATURES`` values switching off, from the top, each group of numpy's
    CPU-specific loops this machine runs ("" first: all on)."""
    try:
        from numpy._core import _multiarray_umath as umath
    except ImportError:  # numpy 1.x
        from numpy.core import _multiarray_umath as umath  # type: ignore[no-redef]

    present = [t for t in umath.__cpu_dispatch__ if umath.__cpu_features__.get(t)]
    return [" ".join(present[i:]) for i in range(len(present), -1, -1)]


def _run(code: str, disabled: str, *args: str) -> str:
    """``code``'s last line of output, run with numpy's ``disabled`` loops off (a setting the
    test's own environment has is replaced: each run names its own)."""
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": disabled, "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip().splitlines()[-1]


def test_same_bits_with_every_numpy_cpu_loop():
    settings_ = _dispatch_settings()
    if len(settings_) < 2:
        pytest.skip("this CPU runs only numpy's baseline loops: there is no other loop to compare with")
    runs = {s: json.loads(_run(_DIGESTS, s)) for s in settings_}
    assert len({tuple(r["detmath"]) for r in runs.values()}) == 1, runs
    # The control: numpy's own log and exp change with the loops switched off, which is what
    # detmath is for — float64 between AVX-512 and AVX2, float32 between AVX2 and the x86-64
    # baseline (measured). Asserted on x86-64 CPUs with those loops; elsewhere not known.
    if {"X86_V3", "X86_V4", "AVX2", "AVX512F"} & set(" ".join(settings_).split()):
        assert len({tuple(r["numpy"]) for r in runs.values()}) > 1, runs


_SAMPLE = """
import hashlib, sys
import pyarrow.parquet as pq
from assetkit.library import Library
from assetkit.poses.sample import PoseSampleParams, sample_poses
sample_poses(Library(sys.argv[1]), PoseSampleParams(n=5000, components=6, seed=3), sys.argv[2])
t = pq.read_table(sys.argv[2])
print(hashlib.sha256(t["weight"].to_numpy().tobytes() + t["frame"].to_numpy().tobytes()).hexdigest())
"""


def test_sampled_weights_keep_their_bytes_on_every_cpu_loop(tmp_path):
    settings_ = _dispatch_settings()
    if len(settings_) < 2:
        pytest.skip("this CPU runs only numpy's baseline loops: there is no other loop to compare with")
    lib = build_library(tmp_path / "lib")
    sample_poses(lib, PoseSampleParams(n=10, components=6, seed=3), tmp_path / "first.parquet")  # stores the classes
    assert pq.read_table(tmp_path / "first.parquet").num_rows == 10
    digests = {_run(_SAMPLE, s, str(lib.root), str(tmp_path / f"{i}.parquet")) for i, s in enumerate(settings_)}
    assert len(digests) == 1
    assert hashlib.sha256(b"").hexdigest() not in digests


_RECIPES = """
import hashlib, sys
from pathlib import Path
from assetkit.library import Library
from assetkit.recipes.params import RecipeParams
from assetkit.recipes.shards import write_recipes
result = write_recipes(Library(sys.argv[1], embedded=True), RecipeParams(n=3000, seed=5, shards=2), Path(sys.argv[2]))
shards = [(Path(sys.argv[2]) / s["file"]).read_bytes() for s in result.manifest["shards"]]
print(hashlib.sha256(b"".join(shards)).hexdigest())
"""


def test_recipes_keep_their_bytes_on_every_cpu_loop(default_lib, tmp_path):
    """All six stages of ``sample`` on the embedded library, built once (its fits and texture
    statistics are computed when it is built, and those do depend on the CPU)."""
    settings_ = _dispatch_settings()
    if len(settings_) < 2:
        pytest.skip("this CPU runs only numpy's baseline loops: there is no other loop to compare with")
    digests = {_run(_RECIPES, s, str(default_lib.root), str(tmp_path / f"r{i}")) for i, s in enumerate(settings_)}
    assert len(digests) == 1
