"""Tests of envcomplex.sim.scenario: seeded per-episode randomisation."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import pytest
from highway_env.vehicle.behavior import AggressiveVehicle

from envcomplex.sim.scenario import (
    ScenarioRandomization,
    ScenarioRanges,
    sample_scenario,
)


def test_same_seed_same_scenario_and_traffic() -> None:
    env = ScenarioRandomization(gym.make("highway-fast-v0"))
    obs_a, info_a = env.reset(seed=3)
    steps_a = [env.step(1)[0] for _ in range(3)]
    obs_b, info_b = env.reset(seed=3)
    steps_b = [env.step(1)[0] for _ in range(3)]
    assert info_a["scenario"] == info_b["scenario"]
    np.testing.assert_array_equal(obs_a, obs_b)
    for a, b in zip(steps_a, steps_b):
        np.testing.assert_array_equal(a, b)
    scenarios = {tuple(env.reset(seed=s)[1]["scenario"].values()) for s in range(8)}
    assert len(scenarios) == 8


def test_scenario_is_applied_to_highway() -> None:
    ranges = ScenarioRanges(lanes_count=(2,), vehicles_count=(7, 7), aggressive_share=(1.0, 1.0))
    env = ScenarioRandomization(gym.make("highway-fast-v0"), ranges)
    _, info = env.reset(seed=0)
    base = env.unwrapped
    assert base.config["lanes_count"] == 2 and info["scenario"]["lanes_count"] == 2
    others = [v for v in base.road.vehicles if v is not base.vehicle]
    assert len(others) == 7
    assert all(isinstance(v, AggressiveVehicle) for v in others)
    assert info["scenario"]["aggressive_vehicles"] == 7


def test_no_aggressive_share_keeps_idm_vehicles() -> None:
    env = ScenarioRandomization(
        gym.make("highway-fast-v0"), ScenarioRanges(aggressive_share=(0, 0))
    )
    env.reset(seed=1)
    assert not any(isinstance(v, AggressiveVehicle) for v in env.unwrapped.road.vehicles)


def test_fixed_roads_report_no_road_fields() -> None:
    env = ScenarioRandomization(gym.make("roundabout-v1"))
    _, info = env.reset(seed=0)
    s = info["scenario"]
    assert s["lanes_count"] is None and s["vehicles_count"] is None
    assert s["condition"] in ("day", "night", "rain")


def test_conditions_follow_their_probabilities() -> None:
    rng = np.random.default_rng(0)
    drawn = [sample_scenario(rng, ScenarioRanges()).condition for _ in range(2000)]
    assert abs(drawn.count("day") / 2000 - 0.6) < 0.04


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"vehicles_density": (0.0, 1.0)}, "vehicles_density"),
        ({"vehicles_count": (5, 2)}, "vehicles_count"),
        ({"lanes_count": ()}, "lanes_count"),
        ({"aggressive_share": (0.2, 1.5)}, "aggressive_share"),
        ({"condition_probs": (0.5, 0.5)}, "condition_probs"),
    ],
)
def test_bad_ranges(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        ScenarioRanges(**kwargs)


def test_unknown_range_key_is_named() -> None:
    with pytest.raises(TypeError, match="vehicle_count"):
        ScenarioRanges.from_dict({"vehicle_count": (1, 2)})
    assert ScenarioRanges.from_dict({"lanes_count": [3]}).lanes_count == (3,)
