"""Tests of envcomplex.sim.rubric: keyframe measurements, the score, levels, calibration."""

from __future__ import annotations

import math

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import pytest
from highway_env.vehicle.behavior import IDMVehicle

from envcomplex.sim.detectors.oracle import OracleDetector
from envcomplex.sim.rubric import (
    FEATURE_NAMES,
    TABLE_II_FREQUENCIES,
    KeyframeView,
    calibrate_thresholds,
    features_score,
    keyframe_view,
    score_to_level,
    window_features,
    window_score,
)

SIZE = (640, 360)
EMPTY = KeyframeView(0.0, 0.0)


def test_keyframe_view_counts_by_height_and_sums_areas() -> None:
    assert keyframe_view(np.zeros((0, 4)), SIZE) == EMPTY
    whole = [0, 0, 64, 10]  # 10 px = 1/36 of 360: one whole object; 640 px^2
    half = [100, 100, 110, 105]  # 5 px high: half an object
    tall = [0, 0, 320, 180]  # counts once, covers a quarter of the image
    v = keyframe_view(np.array([whole, half, tall], float), SIZE)
    assert v.traffic == pytest.approx(2.5)
    assert v.coverage == pytest.approx((640 + 50 + 320 * 180) / (640 * 360))
    # resolution-free: the same scene at 1280x720
    assert keyframe_view(np.array([whole, half, tall]) * 2.0, (1280, 720)) == pytest.approx(v)
    with pytest.raises(ValueError, match="image_size"):
        keyframe_view(np.zeros((0, 4)), (0, 360))


def test_score_terms_by_hand() -> None:
    assert window_score([EMPTY], crashed=False) == 0.0
    assert window_score([KeyframeView(3.0, 0.0)], crashed=False) == pytest.approx(1.0)
    assert window_score([KeyframeView(0.0, 0.03)], crashed=False) == pytest.approx(1.0)
    assert window_score([EMPTY], crashed=True) == pytest.approx(2.0)
    # means over the keyframes
    assert window_score([KeyframeView(6.0, 0.0), EMPTY], crashed=False) == pytest.approx(1.0)
    # approach: the coverage's mean growth per keyframe, where it grows
    views = [KeyframeView(0.0, c) for c in (0.0, 0.004, 0.0)]  # up 0.004, then down
    f = window_features(views, crashed=False)
    assert f["approach"] == pytest.approx(0.002) and f["coverage"] == pytest.approx(0.004 / 3)
    assert features_score(f) == pytest.approx(1.0 + (0.004 / 3) / 0.03)
    assert window_features(views[::-1], crashed=False)["approach"] == pytest.approx(0.002)
    assert window_features([views[0]], crashed=False)["approach"] == 0.0


def test_window_features_are_what_features_score_takes() -> None:
    f = window_features([KeyframeView(1.0, 0.01)] * 12, crashed=True)
    assert tuple(f) == FEATURE_NAMES and f["crashed"] == 1.0
    assert features_score(f) == pytest.approx(window_score([KeyframeView(1.0, 0.01)] * 12, True))
    with pytest.raises(ValueError, match="miss"):
        features_score({"traffic": 1.0})
    with pytest.raises(ValueError, match="at least one keyframe"):
        window_score([], crashed=False)


def test_levels_and_threshold_checks() -> None:
    t = (1.0, 2.0, 3.0, 4.0)
    assert [score_to_level(s, t) for s in (0.0, 0.99, 1.0, 2.5, 3.99, 4.0, 9.0)] == [
        0,
        0,
        1,
        2,
        3,
        4,
        4,
    ]
    with pytest.raises(ValueError, match="4 increasing"):
        score_to_level(1.0, (1.0, 1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="finite"):
        score_to_level(math.nan, t)


def test_calibration_reproduces_table_ii() -> None:
    scores = np.random.default_rng(0).gamma(2.0, 0.7, 20_000)
    t = calibrate_thresholds(scores)
    shares = np.bincount([score_to_level(s, t) for s in scores], minlength=5) / len(scores)
    np.testing.assert_allclose(shares, TABLE_II_FREQUENCIES, atol=0.002)
    with pytest.raises(ValueError, match="at least 20"):
        calibrate_thresholds([1.0, 2.0])
    with pytest.raises(ValueError, match="frequencies"):
        calibrate_thresholds(scores, (0.5, 0.5, 0.0, 0.0, 0.0))


def test_calibration_keeps_thresholds_increasing_under_ties() -> None:
    t = calibrate_thresholds([0.0] * 90 + [1.0] * 10)
    assert all(b > a for a, b in zip(t, t[1:]))


@pytest.fixture
def scene():
    """highway-fast-v0 with the ego alone at 25 m/s, then vehicles placed by the test."""
    env = gym.make("highway-fast-v0")
    env.reset(seed=0)
    base = env.unwrapped
    ego = base.vehicle
    base.road.vehicles[:] = [ego]
    ego.speed = 25.0

    def place(dx: float, lane: int, speed: float) -> IDMVehicle:
        lane_index = ("0", "1", lane)
        position = base.road.network.get_lane(lane_index).position(ego.position[0] + dx, 0)
        v = IDMVehicle(base.road, position, heading=0.0, speed=speed)
        base.road.vehicles.append(v)
        return v

    return env, ego, place


def view(env) -> KeyframeView:
    return keyframe_view(OracleDetector(*SIZE).detect_env(env).boxes, SIZE)


def test_the_rubric_judges_only_what_the_dashcam_shows(scene) -> None:
    env, ego, place = scene
    assert view(env) == EMPTY
    lane = ego.lane_index[2]
    place(-12.0, lane, 35.0)  # right behind, closing in fast: the camera does not see it
    assert view(env) == EMPTY
    lead = place(20.0, lane, 20.0)
    seen = view(env)
    assert seen.traffic == pytest.approx(1.0) and seen.coverage > 0
    place(40.0, lane, 20.0)  # hidden behind the lead: the oracle drops it
    assert view(env) == pytest.approx(seen)
    lead.position = lead.position - np.array([10.0, 0.0])  # the lead 10 m nearer
    nearer = view(env)
    assert nearer.coverage > 2 * seen.coverage  # it grows with the square of nearness
    f = window_features([seen, nearer], crashed=False)
    assert f["approach"] == pytest.approx(nearer.coverage - seen.coverage)


def test_simulated_windows_are_reproducible_and_calibratable() -> None:
    from envcomplex.sim.rubric.calibrate import simulate_window_scores

    a = simulate_window_scores(24, seed=3)
    np.testing.assert_array_equal(a, simulate_window_scores(24, seed=3))
    assert a.shape == (24,) and (a >= 0).all() and len(set(a.tolist())) > 5
    t = calibrate_thresholds(a)
    assert all(y > x for x, y in zip(t, t[1:]))


def test_calibration_scores_windows_as_the_wrapper_does() -> None:
    """The command measures windows without ComplexityObservation (which sits above the
    simulator), and must give its ``info["complexity_true_score"]`` step for step."""
    from envcomplex.sim.rubric.calibrate import _WindowRubric
    from envcomplex.sim.scenario import ScenarioRandomization
    from envcomplex.wrappers import ComplexityObservation

    wrapped = ComplexityObservation(
        ScenarioRandomization(gym.make("highway-fast-v0")), classifier=None
    )
    rubric = _WindowRubric(ScenarioRandomization(gym.make("highway-fast-v0")))
    _, info = wrapped.reset(seed=7)
    rubric.reset(seed=7)
    expected, got = [info["complexity_true_score"]], [rubric.score()]
    for action in [1, 3, 3, 0, 1, 4, 2, 1]:
        info = wrapped.step(action)[-1]
        rubric.env.step(action)
        expected.append(info["complexity_true_score"])
        got.append(rubric.score())
    wrapped.close()
    rubric.close()
    assert got == expected and len(set(got)) > 2
