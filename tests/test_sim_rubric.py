"""Tests of envcomplex.sim.rubric: the measured scene, the score, levels and calibration."""

from __future__ import annotations

import math

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import pytest
from highway_env.vehicle.behavior import IDMVehicle

from envcomplex.sim.rubric import (
    FEATURE_NAMES,
    MAX_TTC_S,
    TABLE_II_FREQUENCIES,
    VIEW_RANGE_M,
    SceneFrame,
    SceneObserver,
    calibrate_thresholds,
    features_score,
    score_to_level,
    window_features,
    window_score,
)

QUIET = SceneFrame(0, math.inf, math.inf, 0.0, 0, 0.0, False)


def frame(**changes) -> SceneFrame:
    return SceneFrame(**{**QUIET.to_dict(), **changes})


def test_score_terms_by_hand() -> None:
    assert window_score([QUIET]) == 0.0
    assert window_score([frame(n_in_view=8)]) == pytest.approx(1.0)
    assert window_score([frame(min_gap_m=10.0)]) == pytest.approx(0.5)
    assert window_score([frame(min_ttc_s=2.5)]) == pytest.approx(0.5)
    assert window_score([frame(rel_speed=10.0)]) == pytest.approx(0.5)
    assert window_score([frame(lane_changes=1), frame(lane_changes=1)]) == pytest.approx(0.5)
    assert window_score([frame(hard_brake_s=0.6)]) == pytest.approx(0.3)
    assert window_score([frame(hard_brake_s=9.0)]) == pytest.approx(1.0)  # capped at 2 s
    assert window_score([QUIET, frame(crashed=True)]) == pytest.approx(2.0)
    # means over the window for counts and speeds, worst case for gaps and TTC
    assert window_score([frame(n_in_view=8), QUIET]) == pytest.approx(0.5)
    assert window_score([frame(min_gap_m=0.0), QUIET]) == pytest.approx(1.0)


def test_window_features_are_finite_and_score_like_the_frames() -> None:
    frames = [frame(n_in_view=3, min_gap_m=12.0, lane_changes=1), QUIET, frame(crashed=True)]
    f = window_features(frames)
    assert tuple(f) == FEATURE_NAMES
    assert f["n_in_view"] == pytest.approx(1.0) and f["min_gap_m"] == 12.0
    assert f["min_ttc_s"] == MAX_TTC_S and f["crashed"] == 1.0  # capped: JSON-safe
    assert window_features([QUIET])["min_gap_m"] == VIEW_RANGE_M
    assert features_score(f) == pytest.approx(window_score(frames))
    with pytest.raises(ValueError, match="miss"):
        features_score({"n_in_view": 1.0})


def test_score_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="at least one frame"):
        window_score([])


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


def test_observer_measures_gap_ttc_and_view(scene) -> None:
    env, ego, place = scene
    lane = ego.lane_index[2]
    place(20.0, lane, 20.0)  # 20 m ahead in the ego's lane, 5 m/s slower
    place(-45.0, lane, 25.0)  # behind, beyond 40 m: not in view, not closing, not near
    f = SceneObserver().observe(env, dt=0.2)
    assert f.n_in_view == 1
    assert f.min_gap_m == pytest.approx(20.0 - 5.0)  # centre distance minus two half lengths
    assert f.min_ttc_s == pytest.approx(15.0 / 5.0)
    assert f.rel_speed == pytest.approx(5.0)  # the 40 m neighbourhood: only the one ahead
    assert (f.lane_changes, f.hard_brake_s, f.crashed) == (0, 0.0, False)


def test_observer_judges_only_what_the_dashcam_shows(scene) -> None:
    env, ego, place = scene
    lane = ego.lane_index[2]
    place(-12.0, lane, 35.0)  # right behind, closing in fast: the camera does not see it
    lanes = env.unwrapped.config["lanes_count"]
    v = place(2.0, (lane + 1) % lanes, 25.0)  # beside, outside the field of view
    f = SceneObserver().observe(env, dt=0.2)
    assert (f.n_in_view, f.min_gap_m, f.min_ttc_s, f.rel_speed) == (0, math.inf, math.inf, 0.0)
    observer = SceneObserver()
    observer.observe(env, dt=0.2)
    v.speed -= 1.0  # it brakes hard, out of view
    assert observer.observe(env, dt=0.2).hard_brake_s == 0.0


def test_observer_counts_lane_changes_and_hard_braking(scene) -> None:
    env, ego, place = scene
    other_lane = (ego.lane_index[2] + 1) % env.unwrapped.config["lanes_count"]
    v = place(15.0, other_lane, 25.0)
    observer = SceneObserver()
    observer.observe(env, dt=0.2)
    v.lane_index = (v.lane_index[0], v.lane_index[1], ego.lane_index[2])  # it cuts in
    v.speed -= 1.0  # -5 m/s² over 0.2 s
    f = observer.observe(env, dt=0.2)
    assert (f.lane_changes, f.hard_brake_s) == (1, pytest.approx(0.2))  # one vehicle, 0.2 s
    f = observer.observe(env, dt=0.2)  # nothing new happened since
    assert (f.lane_changes, f.hard_brake_s) == (0, 0.0)
    observer.reset()
    assert observer.observe(env, dt=0.2).lane_changes == 0
    with pytest.raises(ValueError, match="dt must be positive"):
        observer.observe(env, dt=0.0)


def test_empty_road(scene) -> None:
    env, _, _ = scene
    f = SceneObserver().observe(env, dt=0.2)
    assert (f.n_in_view, f.min_gap_m, f.min_ttc_s) == (0, math.inf, math.inf)
    assert window_score([f]) == 0.0


def test_simulated_windows_are_reproducible_and_calibratable() -> None:
    from envcomplex.sim.rubric import simulate_window_scores

    a = simulate_window_scores(24, seed=3)
    np.testing.assert_array_equal(a, simulate_window_scores(24, seed=3))
    assert a.shape == (24,) and (a >= 0).all() and len(set(a.tolist())) > 5
    t = calibrate_thresholds(a)
    assert all(y > x for x, y in zip(t, t[1:]))
