"""Frame weights w = c * m^p: hand-computed references, balance, ESS, NaN input, bad arguments."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from assetkit import detmath
from assetkit.errors import BadArgument
from assetkit.poses import weights
from assetkit.poses.features import mean_joint_angle
from assetkit.poses.weights import effective_sample_size, frame_weights, pairwise_sums, sampling_cdf


def test_reference_values_by_hand():
    is_t = np.array([True, False, False])
    m = np.array([0.1, 0.2, 0.4])
    p, s = frame_weights(is_t, m, tpose_weight=0.05, interest_power=1.0)
    # w = [0.05*0.1, 0.2, 0.4] = [0.005, 0.2, 0.4], total 0.605
    assert np.allclose(p, [0.005 / 0.605, 0.2 / 0.605, 0.4 / 0.605])
    assert s.tpose_share_before == pytest.approx(1 / 3)
    assert s.tpose_share_after == pytest.approx(0.005 / 0.605)
    # ESS = (sum p)^2 / sum p^2 = 0.605^2 / (0.005^2 + 0.2^2 + 0.4^2)
    assert s.ess_after == pytest.approx(0.605**2 / (0.005**2 + 0.04 + 0.16))
    assert s.ess_before == 3


def test_power_two_and_zero():
    m = np.array([0.5, 1.0])
    p, _ = frame_weights(np.array([False, False]), m, interest_power=2.0)
    assert np.allclose(p, [0.25 / 1.25, 1.0 / 1.25])
    p0, _ = frame_weights(np.array([False, False]), m, interest_power=0.0)
    assert np.allclose(p0, [0.5, 0.5])


def test_balance_dataset_equalises_totals():
    is_t = np.zeros(5, dtype=bool)
    m = np.array([1.0, 1.0, 1.0, 1.0, 2.0])
    codes = np.array([0, 0, 0, 0, 1])  # dataset 0 has four frames, dataset 1 one
    p, _ = frame_weights(is_t, m, codes, balance="dataset")
    assert p[:4].sum() == pytest.approx(0.5) and p[4] == pytest.approx(0.5)
    assert np.allclose(p[:4], 0.125)


def test_ess_reference():
    assert effective_sample_size(np.ones(10)) == pytest.approx(10)
    assert effective_sample_size(np.array([1.0, 0, 0, 0])) == pytest.approx(1)
    assert effective_sample_size(np.zeros(3)) == 0.0


def test_mean_joint_angle_reference():
    body = np.zeros((2, 63))
    body[0, 0:3] = [0.3, 0.4, 0.0]  # |.| = 0.5 on one of 21 joints
    body[1, :] = np.tile([0.0, 0.0, 0.2], 21)
    assert np.allclose(mean_joint_angle(body), [0.5 / 21, 0.2])


def test_nd_input_is_flattened_per_frame():
    body = np.random.default_rng(0).normal(size=(3, 63))
    assert mean_joint_angle(body).shape == (3,)


@pytest.mark.parametrize(
    "kwargs, text",
    [
        ({"tpose_weight": -1.0}, "tpose-weight"),
        ({"tpose_weight": float("nan")}, "tpose-weight"),
        ({"interest_power": float("inf")}, "interest-power"),
        ({"balance": "subject"}, "balance must be one of none, dataset"),
    ],
)
def test_bad_arguments(kwargs, text):
    with pytest.raises(BadArgument, match=text):
        frame_weights(np.zeros(2, bool), np.ones(2), **kwargs)


def test_all_zero_weight_is_an_error():
    with pytest.raises(BadArgument, match="zero weight"):
        frame_weights(np.ones(3, bool), np.ones(3), tpose_weight=0.0)


def test_balance_needs_datasets():
    with pytest.raises(BadArgument, match="dataset of every frame"):
        frame_weights(np.zeros(2, bool), np.ones(2), balance="dataset")


def test_body_6d_matches_rotation_matrices():
    from assetkit.poses.features import body_6d
    from assetkit.poses.rotations import axis_angle_to_matrix, matrix_to_6d

    rng = np.random.default_rng(5)
    body = rng.normal(0, 1.0, (50, 63))
    body[0] = 0.0
    body[1, :3] = [1e-6, 0, 0]  # the small-angle branch
    body[2, :3] = [np.pi - 1e-7, 0, 0]
    ref = matrix_to_6d(axis_angle_to_matrix(body.reshape(50, 21, 3))).reshape(50, 126)
    assert np.allclose(body_6d(body), ref, atol=1e-6)
    assert np.array_equal(body_6d(np.zeros((1, 63)))[0], np.tile([1, 0, 0, 0, 1, 0], 21).astype(np.float32))


def test_extreme_interest_power_stays_finite():
    m = np.array([0.5, 0.9, 1.2, 1.5])
    p, s = frame_weights(np.zeros(4, bool), m, interest_power=3000.0)
    assert np.isfinite(p).all() and p.sum() == pytest.approx(1.0)
    assert p[3] == pytest.approx(1.0)  # (1.5/1.2)^3000: all weight on the largest m
    p, _ = frame_weights(np.zeros(4, bool), m, interest_power=-3000.0)
    assert p[0] == pytest.approx(1.0)
    p, _ = frame_weights(np.zeros(3, bool), np.array([0.0, 0.5, 1.0]), interest_power=-1.0)
    assert p[0] == 0.0 and p[1] == pytest.approx(2 / 3)  # m = 0 has no interest for p != 0


# --- blocked weights (sampling_cdf): the same bits as the whole-array computation --------------


def _whole_array_reference(q, m, codes, tpose_weight, interest_power, balance):
    """The weights as one expression over whole arrays (the definition the blocks must match)."""
    qq = np.clip(np.asarray(q, dtype=np.float64), 0.0, 1.0)
    mm = np.asarray(m, dtype=np.float64)
    c = 1.0 - qq * (1.0 - tpose_weight)
    # detmath, not numpy: numpy's log rounds by CPU. p = 1 (the default) takes one log, of c * m.
    if interest_power == 1 and tpose_weight <= weights.ONE_LOG_MAX_WEIGHT:
        logw = detmath.log(c * mm)
    else:
        logw = detmath.log(c)
        if interest_power != 0:
            logw = logw + np.where(mm > 0, interest_power * detmath.log(np.where(mm > 0, mm, 1.0)), -np.inf)
    fin = np.isfinite(logw)
    w = np.zeros_like(mm)
    w[fin] = detmath.exp(logw[fin] - logw[fin].max())
    if balance == "dataset":
        totals = np.bincount(codes, weights=w)
        scale = np.zeros_like(totals)
        scale[totals > 0] = 1.0 / totals[totals > 0]
        w = w * scale[codes]
    p = w / w.sum()
    return p, qq


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    n=st.integers(1, 3000),
    block=st.sampled_from([8, 64, 200, 1 << 16]),
    balance=st.sampled_from(["none", "dataset"]),
    power=st.sampled_from([0.0, 1.0, 2.5, -1.0]),
    tw=st.sampled_from([0.0, 0.05, 1.0]),
    seed=st.integers(0, 2**16),
)
def test_blocked_weights_are_bit_identical(monkeypatch, n, block, balance, power, tw, seed):
    """Any block size: probabilities, CDF and summary sums have the whole-array bits, and a
    frame's probability recomputed from its own values (as draws do) equals its entry."""
    rng = np.random.default_rng(seed)
    q = (rng.random(n) ** 3).astype(np.float32)
    q[rng.random(n) < 0.2] = 1.0
    m = (rng.random(n) * 1.5).astype(np.float32)
    m[rng.random(n) < 0.05] = 0.0
    m[0] = 0.7  # at least one frame with weight
    q[0] = 0.0
    codes = rng.integers(0, 5, n)
    p_ref, qq = _whole_array_reference(q, m, codes, tw, power, balance)
    monkeypatch.setattr(weights, "BLOCK", block)  # set on every example: no state carried over
    kw = dict(tpose_weight=tw, interest_power=power, balance=balance)
    p, s = frame_weights(q, m, codes, **kw)
    assert np.array_equal(p, p_ref)
    assert s.tpose_share_before == float(qq.mean()) and s.tpose_share_after == float(np.sum(p_ref * qq))
    assert s.ess_after == float(p_ref.sum() ** 2 / np.sum(p_ref * p_ref))
    model, cdf, s2 = sampling_cdf(
        n, lambda lo, hi: q[lo:hi], lambda lo, hi: m[lo:hi], lambda lo, hi: codes[lo:hi], datasets=5, **kw
    )
    c = np.cumsum(p_ref)
    assert np.array_equal(cdf, c / c[-1]) and s2 == s
    pick = rng.integers(0, n, 50)
    assert np.array_equal(model.probabilities(q[pick], m[pick], codes[pick]), p_ref[pick])


@settings(max_examples=40, deadline=None)
@given(n=st.integers(0, 5000), block=st.sampled_from([8, 128, 136, 1000, 4096]), seed=st.integers(0, 2**16))
def test_pairwise_sums_match_numpy_sum(n, block, seed):
    a = np.random.default_rng(seed).random(n) ** 5
    b = -a[::-1].copy()
    got = pairwise_sums(n, lambda lo, hi: [float(np.add.reduce(a[lo:hi])), float(np.add.reduce(b[lo:hi]))], block)
    assert got == [float(np.sum(a)), float(np.sum(b))]


def test_summary_does_not_depend_on_blas_threads():
    """ESS used a BLAS dot product, whose threaded kernel rounds with the thread count."""
    from threadpoolctl import threadpool_limits

    q = np.zeros(300_000, dtype=np.float32)
    m = np.random.default_rng(1).random(300_000).astype(np.float32)
    with threadpool_limits(1):
        _, one = frame_weights(q, m)
    with threadpool_limits(2):
        _, two = frame_weights(q, m)
    assert one == two


def test_sampling_cdf_all_zero_is_an_error():
    q = np.ones(10, dtype=np.float32)
    with pytest.raises(BadArgument, match="zero weight"):
        sampling_cdf(10, lambda lo, hi: q[lo:hi], lambda lo, hi: q[lo:hi], tpose_weight=0.0)


@pytest.mark.parametrize("balance", ["none", "dataset"])
def test_each_pass_reads_only_its_columns(monkeypatch, balance):
    """Per block: T-pose probability twice (log weights, summary), interest once, dataset codes
    twice when balanced (totals, scaling) and never otherwise; the weights are those of
    ``frame_weights`` on the whole arrays."""
    rng = np.random.default_rng(3)
    n, block = 1000, 128
    q, m, codes = rng.random(n).astype(np.float32), rng.random(n).astype(np.float32), rng.integers(0, 3, n)
    reads = {"q": 0, "m": 0, "codes": 0}

    def reader(name, a):
        def read(lo, hi):
            reads[name] += 1
            return a[lo:hi]

        return read

    monkeypatch.setattr(weights, "BLOCK", block)
    _, cdf, _ = sampling_cdf(n, reader("q", q), reader("m", m), reader("codes", codes), balance=balance, datasets=3)
    blocks = -(-n // block)
    assert reads == {"q": 2 * blocks, "m": blocks, "codes": 2 * blocks if balance == "dataset" else 0}
    p, _ = frame_weights(q, m, codes, balance=balance)
    c = np.cumsum(p)
    assert np.array_equal(cdf, c / c[-1])


@pytest.mark.parametrize("balance", ["none", "dataset"])
@pytest.mark.parametrize("tw", [0.0, 0.05, 1.0, 7.0])
def test_one_log_for_p_one_means_the_same_weights(balance, tw):
    """p = 1 takes log(c * m), other p log c + p log m: the same weights to rounding (against
    p = 1 + 2**-52, which takes the general path), and the same zeros."""
    rng = np.random.default_rng(8)
    q = rng.random(5000).astype(np.float32)
    q[:50] = 1.0
    m = (rng.random(5000) * 3).astype(np.float32)
    m[50:80] = 0.0
    codes = rng.integers(0, 4, 5000)
    one, _ = frame_weights(q, m, codes, tpose_weight=tw, interest_power=1.0, balance=balance)
    near, _ = frame_weights(q, m, codes, tpose_weight=tw, interest_power=1.0 + 2.0**-52, balance=balance)
    assert np.array_equal(one == 0, near == 0) and (one[50:80] == 0).all()
    assert np.allclose(one, near, rtol=1e-13, atol=0.0)


def test_huge_tpose_weight_keeps_the_favoured_frames():
    """c * m would overflow for a T-pose weight near the float64 maximum: the two-log path."""
    p, _ = frame_weights(np.array([1.0, 0.5, 0.0]), np.array([3.0, 3.0, 3.0]), tpose_weight=1e308)
    near, _ = frame_weights(
        np.array([1.0, 0.5, 0.0]), np.array([3.0, 3.0, 3.0]), tpose_weight=1e308, interest_power=1.0 + 2.0**-52
    )
    assert p[0] == pytest.approx(2 / 3) and p[1] == pytest.approx(1 / 3) and np.allclose(p, near, rtol=1e-13)
