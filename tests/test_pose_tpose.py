"""T-pose classes by what they are: component means against the rest pose, on libraries with
realistic holds (per-subject variation up to 0.15 rad, random lengths) and without any T-pose.

The issue's targets, for seeds 0..4 and 6..12 components: >= 95 % of hold frames get
``tpose_prob >= 0.5`` and <= 2 % of motion frames do; with no T-pose in the library, <= 1 % of
frames do. A representative (seed, components) subset runs by default; the whole grid is
``slow`` (``pytest -m slow``).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from assetkit.cli import app
from assetkit.errors import BadArgument
from assetkit.poses.classify import fit_classes, load_classes
from assetkit.poses.features import mean_joint_angle, rotation_angle
from assetkit.poses.tpose import DEFAULT_TPOSE_THRESHOLD, component_rest_distances, joint_cosines
from assetkit.poses.weights import frame_weights
from tests.tpose_fixtures import HOLD, MOTION, build, hold_sources, no_tpose_sources

FAST = [(0, 6), (1, 8), (2, 10), (3, 12), (4, 7)]
GRID = [p for p in itertools.product(range(5), range(6, 13)) if p not in FAST]


@pytest.fixture(scope="module")
def holds(tmp_path_factory):
    return build(tmp_path_factory.mktemp("holds"), hold_sources)


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    return build(tmp_path_factory.mktemp("plain"), no_tpose_sources)


def _check_holds(holds, seed, k):
    lib, truth = holds
    with lib.lock():
        c = fit_classes(lib, components=k, seed=seed)
    q = c.tpose_prob
    found = (q[truth == HOLD] >= 0.5).mean()
    false = (q[truth == MOTION] >= 0.5).mean()
    assert found >= 0.95, (seed, k, found, c.meta["tpose_components"])
    assert false <= 0.02, (seed, k, false, c.meta["tpose_components"])
    assert c.tpose_classes and all(p["rest_distance"] <= DEFAULT_TPOSE_THRESHOLD for p in c.meta["tpose_components"])


def _check_plain(plain, seed, k):
    lib, _ = plain
    with lib.lock():
        c = fit_classes(lib, components=k, seed=seed)
    assert (c.tpose_prob >= 0.5).mean() <= 0.01
    assert c.tpose_classes == [] and c.meta["tpose_components"] == []
    # arms down is ~1.1 rad from the T-pose at the shoulders: every class mean is far from rest
    assert min(d for d in c.meta["rest_distance"].values() if d is not None) > 0.9


@pytest.mark.parametrize("seed, k", FAST)
def test_holds_found_and_motion_not(holds, seed, k):
    _check_holds(holds, seed, k)


@pytest.mark.slow
@pytest.mark.parametrize("seed, k", GRID)
def test_holds_found_and_motion_not_whole_grid(holds, seed, k):
    _check_holds(holds, seed, k)


@pytest.mark.parametrize("seed, k", FAST)
def test_no_tpose_library_has_no_tpose_class(plain, seed, k):
    _check_plain(plain, seed, k)


@pytest.mark.slow
@pytest.mark.parametrize("seed, k", GRID)
def test_no_tpose_library_whole_grid(plain, seed, k):
    _check_plain(plain, seed, k)


def test_warm_started_fit_meets_the_targets(tmp_path):
    """Libraries of >= 1,000 fit frames per class are fitted on every 10th frame first, then
    on all from there: the same targets hold on that path."""
    from assetkit.poses.classify import COARSE

    lib, truth = build(tmp_path, hold_sources, subjects=16)
    assert truth.size >= COARSE * 100 * 6
    with lib.lock():
        c = fit_classes(lib, components=6, seed=1)
    assert c.meta["warm_start_frames"] == -(-truth.size // COARSE)
    assert (c.tpose_prob[truth == HOLD] >= 0.5).mean() >= 0.95
    assert (c.tpose_prob[truth == MOTION] >= 0.5).mean() <= 0.02


def test_holds_need_more_than_one_class(holds):
    """Holds varying by subject spread over several classes; all of them count."""
    lib, truth = holds
    with lib.lock():
        c = fit_classes(lib, components=12, seed=3)
    assert len(c.tpose_classes) >= 2
    hold_classes = set(np.unique(c.klass[truth == HOLD]).tolist())
    assert hold_classes <= set(c.tpose_classes)


def test_rest_distance_reference_values():
    body = np.zeros((3, 63))
    body[1, 45:48] = [0.0, 0.0, 1.1]  # joint 16 (left shoulder) rotated 1.1 rad
    body[2, 0:3] = [0.3, 0.0, 0.0]  # joint 1 by 0.3 rad
    cos = joint_cosines(body)
    resp = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    worst, per_joint = component_rest_distances(cos, resp)
    assert np.allclose(worst, [0.0, 1.1, 0.3])
    assert per_joint[1].argmax() == 15 and per_joint[2].argmax() == 0
    # half rest, half arms-down: arccos of the mean cosine, (1 + cos 1.1) / 2, not the mean angle
    worst, _ = component_rest_distances(cos[:2], np.array([[0.5], [0.5]]))
    assert worst[0] == pytest.approx(np.arccos((1 + np.cos(1.1)) / 2))
    # a component with no frames is never a T-pose
    worst, _ = component_rest_distances(cos, np.zeros((3, 1)))
    assert worst[0] == np.inf


def test_spread_component_around_rest_is_not_a_tpose():
    """Joints swinging +-1 rad either side of zero average to the rest pose but are not a T-pose."""
    rng = np.random.default_rng(0)
    body = rng.uniform(-1.0, 1.0, (500, 63))
    worst, _ = component_rest_distances(joint_cosines(body), np.ones((500, 1)))
    assert worst[0] > 1.0


def test_worst_joint_not_average_decides():
    """Standing with the arms down: ~0.1 rad averaged over 21 joints, 1.1 rad at the shoulders."""
    stance = np.zeros((1, 63))
    stance[0, 45:48] = [0.0, 0.0, -1.1]
    stance[0, 48:51] = [0.0, 0.0, 1.1]
    assert mean_joint_angle(stance)[0] == pytest.approx(2.2 / 21)
    worst, _ = component_rest_distances(joint_cosines(stance), np.ones((1, 1)))
    assert worst[0] == pytest.approx(1.1) and worst[0] > DEFAULT_TPOSE_THRESHOLD


def test_down_weighting_in_proportion_to_tpose_prob():
    q = np.array([1.0, 0.5, 0.0])
    m = np.ones(3)
    p, s = frame_weights(q, m, tpose_weight=0.1, interest_power=1.0)
    c = np.array([0.1, 1 - 0.5 * 0.9, 1.0])  # c = 1 - q (1 - w)
    assert np.allclose(p, c / c.sum())
    assert s.tpose_share_before == pytest.approx(0.5)
    assert s.tpose_share_after == pytest.approx(float((p * q).sum()))


def test_interest_wraps_angles():
    a = np.zeros((1, 63))
    b = np.zeros((1, 63))
    a[0, 0:3] = [0.1, 0.0, 0.0]
    b[0, 0:3] = [0.1 - 2 * np.pi, 0.0, 0.0]  # the same rotation, encoded 2 pi further
    assert mean_joint_angle(b)[0] == pytest.approx(mean_joint_angle(a)[0]) == pytest.approx(0.1 / 21)
    c = np.zeros((1, 63))
    c[0, 0:3] = [np.pi + 0.2, 0.0, 0.0]  # = pi - 0.2 about the opposite axis
    assert mean_joint_angle(c)[0] == pytest.approx((np.pi - 0.2) / 21)


@given(st.lists(st.floats(-20, 20), min_size=3, max_size=3), st.integers(-3, 3))
def test_rotation_angle_invariants(v, turns):
    v = np.array(v)
    t = rotation_angle(v)
    assert 0.0 <= t <= np.pi + 1e-12
    norm = np.linalg.norm(v)
    if norm > 1e-6:
        shifted = v * (1 + 2 * np.pi * turns / norm)  # the same rotation, 2 pi * turns further along the axis
        assert rotation_angle(shifted) == pytest.approx(t, abs=1e-9)


def test_threshold_is_an_option_and_checked(holds):
    lib, truth = holds
    with lib.lock():
        tight = fit_classes(lib, components=6, seed=0, tpose_threshold=0.05)
    assert tight.tpose_classes == [] and not tight.is_tpose.any()
    assert load_classes(lib).meta["tpose_threshold"] == 0.05
    for bad in (0.0, -1.0, 4.0, float("nan")):
        with pytest.raises(BadArgument, match="--tpose-threshold"):
            fit_classes(lib, components=6, tpose_threshold=bad)


def test_cli_says_when_no_class_is_tpose_like(plain, tmp_path):
    lib, _ = plain
    runner = CliRunner()
    r = runner.invoke(app, ["classify-poses", "-L", str(lib.root), "--components", "6"])
    assert r.exit_code == 0, r.output
    assert "no T-pose-like component" in r.stderr and "no frame is down-weighted" in r.stdout
    r = runner.invoke(
        app,
        ["sample-poses", "-L", str(lib.root), "--n", "50", "--components", "6", "--out", str(tmp_path / "p.parquet")],
    )
    assert r.exit_code == 0, r.output
    assert "warning: no T-pose-like component" in r.stderr


def test_cli_lists_tpose_classes_with_their_distance(holds):
    lib, _ = holds
    r = CliRunner().invoke(app, ["classify-poses", "-L", str(lib.root), "--components", "6", "--json"])
    assert r.exit_code == 0, r.output
    import json

    meta = json.loads(r.stdout)
    assert meta["tpose_components"] and meta["tpose_threshold"] == DEFAULT_TPOSE_THRESHOLD
    r = CliRunner().invoke(app, ["classify-poses", "-L", str(lib.root), "--components", "6"])
    assert "T-pose components: class" in r.stdout and "<- T-pose" in r.stdout


def test_qa_warns_when_no_class_is_tpose_like(plain):
    from assetkit.qa.run import run_qa

    lib, _ = plain
    report = run_qa(lib, rules=["coverage.poses"])
    [f] = report.findings
    assert f.outcome == "warning" and "no T-pose-like component" in f.message
    assert report.coverage["poses"]["tpose_classes"] == []


def test_qa_pose_section_shows_tpose_distances(holds):
    from assetkit.qa.report_html import report_to_html
    from assetkit.qa.run import run_qa

    lib, _ = holds
    report = run_qa(lib, rules=["coverage.poses"])
    cov = report.coverage["poses"]
    assert cov["tpose_classes"] and set(map(int, cov["tpose_rest_distance"])) == set(cov["tpose_classes"])
    html = report_to_html(report)
    assert "worst joint from the rest pose" in html
    assert f"class {cov['tpose_classes'][0]}: " in html
