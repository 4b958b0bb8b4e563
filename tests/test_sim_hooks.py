"""SimulationStepHook: a callback after every simulation step that survives reset and copies."""

from __future__ import annotations

import copy

import gymnasium as gym
import highway_env  # noqa: F401
import pytest

from envcomplex.sim.hooks import SimulationStepHook


def test_every_simulation_step_is_seen_across_resets():
    env = gym.make("highway-fast-v0", config={"simulation_frequency": 15, "policy_frequency": 5})
    calls = []
    hook = SimulationStepHook(env, lambda e, dt: calls.append(dt), lambda e: calls.append("r"))
    env.reset(seed=0)
    env.step(1)
    assert calls == ["r", 1 / 15, 1 / 15, 1 / 15]
    first_road = env.unwrapped.road
    env.reset(seed=1)
    assert env.unwrapped.road is not first_road  # reset made a new road, and it is hooked
    env.step(1)
    env.step(1)
    assert hook.steps == 6 and calls.count("r") == 2 and len(calls) == 2 + 9
    hook.remove()


def test_on_step_sees_the_state_after_the_step():
    env = gym.make("highway-fast-v0")
    env.reset(seed=0)
    xs = []
    SimulationStepHook(env, lambda e, dt: xs.append(float(e.vehicle.position[0])))
    x0 = float(env.unwrapped.vehicle.position[0])
    env.step(1)
    assert len(xs) == 5 and xs[0] > x0 and xs == sorted(xs)
    assert xs[-1] == float(env.unwrapped.vehicle.position[0])


def test_two_hooks_and_removal_restore_the_env():
    env = gym.make("highway-fast-v0")
    a, b = [], []
    ha = SimulationStepHook(env, lambda e, dt: a.append(dt))
    hb = SimulationStepHook(env, lambda e, dt: b.append(dt))
    env.reset(seed=0)
    env.step(1)
    ha.remove()
    env.step(1)
    assert len(a) == 5 and len(b) == 10 and not ha.active and hb.active
    hb.remove()
    base = env.unwrapped
    assert "_reset" not in base.__dict__ and "_simulate" not in base.__dict__
    assert "step" not in base.road.__dict__
    env.step(1)
    assert len(b) == 10


def test_deep_copies_do_not_fire_and_step_on_their_own():
    env = gym.make("highway-fast-v0")
    calls = []
    SimulationStepHook(env, lambda e, dt: calls.append(e))
    env.reset(seed=0)
    clone = copy.deepcopy(env.unwrapped)
    x = float(env.unwrapped.vehicle.position[0])
    clone.step(1)
    assert calls == [] and float(env.unwrapped.vehicle.position[0]) == x
    assert float(clone.vehicle.position[0]) > x  # the copy really stepped, its own road
    hook2 = SimulationStepHook(clone, lambda e, dt: calls.append(e))  # and can be hooked anew
    clone.step(1)
    assert len(calls) == 5 and all(e is clone for e in calls)
    hook2.remove()


def test_road_swapped_without_reset_is_hooked():
    env = gym.make("highway-fast-v0")
    env.reset(seed=0)
    calls = []
    SimulationStepHook(env, lambda e, dt: calls.append(dt))
    stale = env.unwrapped.road
    env.unwrapped._create_road()  # highway-env's own road builder replaces env.road
    env.unwrapped._create_vehicles()
    assert env.unwrapped.road is not stale
    env.step(1)
    assert len(calls) == 5
    stale.step(0.1)  # the old road no longer counts
    assert len(calls) == 5


def test_rejects_non_highway_env():
    with pytest.raises(TypeError, match="AbstractEnv"):
        SimulationStepHook(gym.make("CartPole-v1"), lambda e, dt: None)
    with pytest.raises(TypeError, match="callable"):
        SimulationStepHook(gym.make("highway-fast-v0"), None)
