"""The kinematics observation without pandas gives highway-env's array, bit for bit, for
every option of KinematicObservation."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import pytest
from highway_env.envs.common.observation import KinematicObservation

from envcomplex.sim import observation

ALL_FEATURES = ["presence", "x", "y", "vx", "vy", "heading", "cos_h", "sin_h", "cos_d",
                "sin_d", "long_off", "lat_off", "ang_off"]  # fmt: skip


@pytest.mark.parametrize(
    ("env_id", "config"),
    [
        ("highway-fast-v0", {}),  # default ranges, filled in on the first call
        (
            "highway-fast-v0",
            {
                "observation": {
                    "type": "Kinematics",
                    "features": ALL_FEATURES,
                    "absolute": True,
                    "normalize": False,
                    "vehicles_count": 8,
                    "see_behind": True,
                    "observe_intentions": True,
                },
            },
        ),
        (
            "highway-fast-v0",  # sparse traffic: rows padded, shuffled, unclipped
            {
                "vehicles_count": 4,
                "observation": {
                    "type": "Kinematics",
                    "order": "shuffled",
                    "clip": False,
                    "vehicles_count": 12,
                    "features_range": {"x": [-50, 50], "vx": [-10, 10], "heading": [-1, 1]},
                },
            },
        ),
        ("highway-fast-v0", {"observation": {"type": "Kinematics", "vehicles_count": 1}}),
        ("merge-v1", {}),  # an obstacle among the objects
        ("roundabout-v1", {}),
    ],
)
def test_same_array_as_highway_env_at_every_step(env_id, config):
    env = gym.make(env_id, config=config)
    env.reset(seed=5)
    rng = np.random.default_rng(0)
    compared = 0
    for _ in range(25):
        obs_type = env.unwrapped.observation_type
        assert type(obs_type) is KinematicObservation
        state = env.unwrapped.np_random.bit_generator.state
        want = KinematicObservation.observe(obs_type)
        state_after = env.unwrapped.np_random.bit_generator.state
        env.unwrapped.np_random.bit_generator.state = state
        got = observation.observe(obs_type)
        assert got.dtype == want.dtype and got.shape == want.shape
        assert np.array_equal(got, want)
        assert env.unwrapped.np_random.bit_generator.state == state_after  # same shuffles
        compared += 1
        _, _, terminated, truncated, _ = env.step(int(rng.integers(5)))
        if terminated or truncated:
            env.reset()
    assert compared == 25


def test_the_first_call_fills_in_the_default_ranges_as_highway_env_does():
    env = gym.make("highway-fast-v0")
    env.reset(seed=0)
    obs_type = env.unwrapped.observation_type
    obs_type.features_range = None
    got = observation.observe(obs_type)
    assert obs_type.features_range is not None  # highway-env's own path ran and set them
    obs_type.features_range = None
    assert np.array_equal(got, KinematicObservation.observe(obs_type))


def test_speed_up_leaves_other_observation_types_alone():
    env = gym.make("highway-fast-v0", config={"observation": {"type": "OccupancyGrid"}})
    env.reset(seed=0)
    obs_type = env.unwrapped.observation_type
    observation.speed_up(obs_type)
    assert "observe" not in obs_type.__dict__
    kinematic = gym.make("highway-fast-v0")
    kinematic.reset(seed=0)
    observation.speed_up(kinematic.unwrapped.observation_type)
    assert kinematic.unwrapped.observation_type.observe.__func__ is observation.observe
