"""ΔC (redmean) and CIEDE2000: hand-computed and published reference values, n-d input,
NaN/Inf, metric selection by name."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assetkit.errors import BadArgument
from assetkit.textures.delta import (
    ciede2000_delta,
    default_max_delta,
    delta,
    metric_column,
    redmean_delta,
    validate_metric,
)


def test_redmean_hand_computed():
    # (200,100,50) vs (180,110,60): r̄ = 190, ΔR = 20, ΔG = -10, ΔB = -10
    # (2 + 190/256)·400 = 1096.875; 4·100 = 400; (2 + 65/256)·100 = 225.390625 -> sum 1722.265625
    assert float(redmean_delta(np.array([200, 100, 50]), np.array([180, 110, 60]))) == pytest.approx(
        math.sqrt(1722.265625), rel=1e-12
    )


def test_redmean_hand_computed_pure_channels():
    # black vs pure red: r̄ = 127.5, ΔR = 255 -> (2 + 127.5/256)·65025 = 130050 + 32385.498046875
    assert float(redmean_delta(np.zeros(3), np.array([255.0, 0, 0]))) == pytest.approx(
        math.sqrt(162435.498046875), rel=1e-12
    )
    # black vs pure green: 4·255² -> 510 exactly
    assert float(redmean_delta(np.zeros(3), np.array([0.0, 255, 0]))) == pytest.approx(510.0, rel=1e-12)


def test_redmean_is_not_the_printed_typo():
    # The report prints (2 + r̄/256) + ΔR²; the weight must multiply ΔR².
    a, b = np.array([200.0, 100, 50]), np.array([180.0, 110, 60])
    typo = math.sqrt((2 + 190 / 256) + 400 + 400 + (2 + 65 / 256) * 100)
    assert float(redmean_delta(a, b)) != pytest.approx(typo, rel=1e-3)


def test_redmean_nd_and_broadcast():
    a = np.random.default_rng(0).uniform(0, 255, (4, 5, 3))
    b = np.random.default_rng(1).uniform(0, 255, (5, 3))
    d = redmean_delta(a, b)
    assert d.shape == (4, 5)
    assert d[2, 3] == pytest.approx(float(redmean_delta(a[2, 3], b[3])))


def test_redmean_nan_does_not_crash():
    d = redmean_delta(np.array([[np.nan, 0, 0], [np.inf, 0, 0]]), np.zeros(3))
    assert np.isnan(d[0]) and not np.isfinite(d[1])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0, 255), min_size=6, max_size=6))
def test_redmean_symmetric_nonnegative_zero_on_identity(v):
    a, b = np.array(v[:3]), np.array(v[3:])
    assert float(redmean_delta(a, b)) == pytest.approx(float(redmean_delta(b, a)), abs=1e-9)
    assert float(redmean_delta(a, b)) >= 0
    assert float(redmean_delta(a, a)) == 0


# Sharma, Wu & Dalal (2005), "The CIEDE2000 color-difference formula: implementation notes,
# supplementary test data...", Table 1, pairs 1, 7 and 17.
SHARMA = [
    ((50.0, 2.6772, -79.7751), (50.0, 0.0, -82.7485), 2.0425),
    ((50.0, 0.0, 0.0), (50.0, -1.0, 2.0), 2.3669),
    ((50.0, 2.5, 0.0), (73.0, 25.0, -18.0), 27.1492),
]


@pytest.mark.parametrize("lab1,lab2,expected", SHARMA)
def test_ciede2000_published_values(lab1, lab2, expected):
    assert float(ciede2000_delta(np.array(lab1), np.array(lab2))) == pytest.approx(expected, abs=1e-4)


def test_ciede2000_nd():
    lab1 = np.array([p[0] for p in SHARMA])
    lab2 = np.array([p[1] for p in SHARMA])
    np.testing.assert_allclose(
        ciede2000_delta(lab1.reshape(3, 1, 3), lab2.reshape(3, 1, 3))[:, 0], [p[2] for p in SHARMA], atol=1e-4
    )


def test_metric_by_name_and_errors():
    assert delta(np.zeros(3), np.array([0.0, 255, 0]), "redmean") == pytest.approx(510.0)
    assert metric_column("redmean") == "srgb8_mean" and metric_column("ciede2000") == "lab_mean"
    assert default_max_delta("redmean") > 0
    with pytest.raises(BadArgument, match="ciede2000, redmean"):
        validate_metric("cie76")
