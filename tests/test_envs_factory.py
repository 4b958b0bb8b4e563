"""Tests of envs.factory: the study's env options (vehicles observed, rewards, speeds)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from envs.factory import REWARDS, SPEEDS


def test_vehicles_observed_sets_the_kinematics_rows() -> None:
    env = gym.make("ComplexityHighway-v0", classifier=None, vehicles_observed=2)
    obs, _ = env.reset(seed=3)
    assert env.observation_space["kinematics"].shape == (2, 5)
    assert obs["kinematics"].shape == (2, 5) and obs in env.observation_space
    obs, *_ = env.step(1)
    assert obs in env.observation_space
    default = gym.make("ComplexityHighway-v0", classifier=None)
    assert default.observation_space["kinematics"].shape == (5, 5)


def test_complexity_still_sees_the_whole_view() -> None:
    """Fewer observed vehicles leave the rubric's view, and so its level, unchanged."""
    levels = []
    for n in (None, 2):
        env = gym.make("ComplexityHighway-v0", classifier=None, vehicles_observed=n)
        env.reset(seed=5)
        levels.append([env.step(1)[-1]["complexity_true_score"] for _ in range(6)])
    np.testing.assert_allclose(levels[0], levels[1])


def test_named_rewards() -> None:
    env = gym.make("ComplexityHighway-v0", classifier=None, reward="crash-averse")
    assert env.unwrapped.config["collision_reward"] == REWARDS["crash-averse"]["collision_reward"]
    assert (
        gym.make("ComplexityHighway-v0", classifier=None).unwrapped.config["collision_reward"] == -1
    )
    with pytest.raises(ValueError, match="reward must be one of"):
        gym.make("ComplexityHighway-v0", classifier=None, reward="gentle")


def test_speed_from_zero_pays_for_speed_below_20() -> None:
    """highway-env pays nothing for speed below 20 m/s; "speed-from-zero" pays from 0 m/s."""
    paid = {}
    for reward in ("highway", "speed-from-zero"):
        env = gym.make("ComplexityHighway-v0", classifier=None, reward=reward)
        env.reset(seed=2)
        env.unwrapped.vehicle.speed = 15.0
        paid[reward] = env.unwrapped._rewards(1)["high_speed_reward"]
    assert paid["highway"] == 0.0
    assert paid["speed-from-zero"] == pytest.approx(0.5, abs=0.01)  # 15 of 30 m/s


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, "2"])
def test_bad_vehicles_observed(bad) -> None:
    with pytest.raises(ValueError, match="vehicles_observed must be an int >= 1"):
        gym.make("ComplexityHighway-v0", classifier=None, vehicles_observed=bad)


def test_full_range_speeds_let_the_ego_slow_below_20() -> None:
    """highway-env's ego cannot target less than 20 m/s; with "full-range" it can stop."""
    env = gym.make("ComplexityHighway-v0", classifier=None, speeds="full-range")
    env.reset(seed=2)
    ego = env.unwrapped.vehicle
    np.testing.assert_allclose(ego.target_speeds, SPEEDS["full-range"])
    for _ in range(5):  # SLOWER, one target speed a step
        env.step(4)
    assert ego.target_speed <= 5 and ego.speed < 10
    default = gym.make("ComplexityHighway-v0", classifier=None)
    default.reset(seed=2)
    for _ in range(5):
        default.step(4)
    assert default.unwrapped.vehicle.target_speed == 20
    with pytest.raises(ValueError, match="speeds must be one of"):
        gym.make("ComplexityHighway-v0", classifier=None, speeds="fast")
