"""FastSimulation drives whole episodes bit for bit as highway-env does, and touches only
the env it wraps."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import pytest

import envs  # noqa: F401  (registers ComplexityHighway-v0)
from envcomplex.sim import neighbours, observation
from envcomplex.sim.fast import FastSimulation


def _drive(env, episodes=2):
    """Every observation, reward and info value of a few seeded episodes."""
    rng = np.random.default_rng(0)
    out = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=10 + episode)
        out.append(obs)
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(int(rng.integers(5)))
            out += [obs, reward, info.get("complexity_true"), info.get("crashed")]
            done = terminated or truncated
    return out


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        if isinstance(x, dict):
            assert x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)
        else:
            assert np.array_equal(x, y)


@pytest.mark.parametrize(
    ("env_id", "config"),
    [
        ("highway-fast-v0", {"vehicles_count": 40, "lanes_count": 4, "vehicles_density": 2}),
        ("highway-fast-v0", {"observation": {"type": "Kinematics", "order": "shuffled"}}),
        ("merge-v1", {}),
    ],
)
def test_episodes_bit_for_bit(env_id, config):
    plain = _drive(gym.make(env_id, config=config))
    fast = _drive(FastSimulation(gym.make(env_id, config=config)))
    _same(plain, fast)


def test_complexity_env_drives_as_without(monkeypatch):
    """``ComplexityHighway-v0`` (which simulates with it) drives exactly as the same env
    with highway-env's own neighbour search and observation."""
    kwargs = {"detector": "oracle", "classifier": "sim", "speeds": "full-range"}
    fast_env = gym.make("ComplexityHighway-v0", **kwargs)
    fast = _drive(fast_env, episodes=1)
    base = fast_env.unwrapped
    assert base.road.neighbour_vehicles.__func__ is neighbours.neighbour_vehicles
    assert base.observation_type.observe.__func__ is observation.observe
    monkeypatch.setattr(neighbours, "speed_up", lambda road: None)
    monkeypatch.setattr(observation, "speed_up", lambda obs_type: None)
    plain_env = gym.make("ComplexityHighway-v0", **kwargs)
    plain = _drive(plain_env, episodes=1)
    assert "neighbour_vehicles" not in plain_env.unwrapped.road.__dict__
    assert "observe" not in plain_env.unwrapped.observation_type.__dict__
    _same(plain, fast)


def test_other_envs_are_untouched():
    fast = FastSimulation(gym.make("highway-fast-v0"))
    plain = gym.make("highway-fast-v0")
    fast.reset(seed=0)
    plain.reset(seed=0)
    assert "neighbour_vehicles" in fast.unwrapped.road.__dict__
    assert "observe" in fast.unwrapped.observation_type.__dict__
    assert "neighbour_vehicles" not in plain.unwrapped.road.__dict__
    assert "observe" not in plain.unwrapped.observation_type.__dict__
