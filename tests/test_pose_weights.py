"""Frame weights w = c * m^p: hand-computed references, balance, ESS, NaN input, bad arguments."""

from __future__ import annotations

import numpy as np
import pytest

from assetkit.errors import BadArgument
from assetkit.poses.features import mean_joint_angle
from assetkit.poses.weights import effective_sample_size, frame_weights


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
