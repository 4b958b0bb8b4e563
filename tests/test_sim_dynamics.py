"""DynamicsRecorder: the bicycle model's yaw rate and accelerations on a steady turn and a brake."""

from __future__ import annotations

import math

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import pytest

from envcomplex.sim.dynamics import DYNAMICS_FIELDS, DynamicsRecorder, slip_angle


def _scripted_env(steering: float, acceleration: float, speed: float):
    """highway-fast-v0 with no traffic and an ego that holds the given action."""
    env = gym.make("highway-fast-v0", config={"vehicles_count": 0, "duration": 100})
    recorder = DynamicsRecorder(env)
    env.reset(seed=0)
    ego = env.unwrapped.vehicle
    ego.act = lambda action=None: None  # the controller no longer overwrites the action
    ego.action = {"steering": steering, "acceleration": acceleration}
    ego.speed = speed
    recorder._after_reset(env.unwrapped)  # the state just set is the start
    return env, recorder


def test_fields_are_bdd_quantities():
    assert DYNAMICS_FIELDS == ("a_x", "v", "a_y", "yaw_rate")


def test_steady_turn_matches_the_bicycle_model():
    delta, v = 0.05, 20.0
    env, rec = _scripted_env(delta, 0.0, v)
    env.step(1)
    env.step(1)
    s = rec.samples
    assert s.shape == (10, 4)  # 5 Hz simulation x 2 policy steps
    beta = math.atan(math.tan(delta) / 2)
    length = env.unwrapped.vehicle.LENGTH
    yaw = v * math.sin(beta) / (length / 2)
    np.testing.assert_allclose(s[:, 3], yaw, rtol=1e-4)
    np.testing.assert_allclose(s[:, 1], v, rtol=1e-6)
    # steady course rate = yaw rate: centripetal v * yaw_rate, seen in the vehicle's axes
    np.testing.assert_allclose(s[:, 2], v * yaw * math.cos(beta), rtol=1e-3)
    np.testing.assert_allclose(s[:, 0], -v * yaw * math.sin(beta), rtol=1e-3, atol=1e-4)
    assert yaw > 0  # positive steering turns towards +y: to the right


def test_left_turn_has_negative_yaw_rate_and_lateral_acceleration():
    env, rec = _scripted_env(-0.05, 0.0, 15.0)
    env.step(1)
    assert (rec.samples[:, 3] < 0).all() and (rec.samples[:, 2] < 0).all()


def test_straight_brake_gives_the_known_deceleration():
    env, rec = _scripted_env(0.0, -4.0, 25.0)
    env.step(1)
    env.step(1)
    s = rec.samples
    np.testing.assert_allclose(s[:, 0], -4.0, rtol=1e-5)
    np.testing.assert_allclose(s[:, 2], 0.0, atol=1e-6)
    np.testing.assert_allclose(s[:, 3], 0.0, atol=1e-6)
    np.testing.assert_allclose(s[:, 1], 25.0 - 4.0 * 0.2 * np.arange(1, 11), rtol=1e-5)
    np.testing.assert_allclose(rec.times_s, 0.2 * np.arange(1, 11), rtol=1e-9)


def test_reset_starts_afresh_and_ring_buffer_bounds():
    env = gym.make("highway-fast-v0")
    rec = DynamicsRecorder(env, max_samples=7)
    env.reset(seed=1)
    env.step(1)
    env.step(1)
    assert len(rec) == 7
    env.reset(seed=2)
    assert len(rec) == 0
    env.step(1)
    assert len(rec) == 5 and rec.times_s[0] == pytest.approx(0.2)
    assert np.isfinite(rec.samples).all()
    rec.close()
    env.step(1)
    assert len(rec) == 5


def test_on_sample_sees_every_sample():
    seen = []
    env = gym.make("highway-fast-v0")
    rec = DynamicsRecorder(env, on_sample=lambda s, t: seen.append((s.copy(), t)))
    env.reset(seed=3)
    env.step(0)
    assert len(seen) == 5
    np.testing.assert_array_equal(np.stack([s for s, _ in seen]), rec.samples)


def test_slip_angle():
    assert slip_angle(0.0) == 0.0
    assert slip_angle(0.3) == pytest.approx(math.atan(math.tan(0.3) / 2))


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_bad_max_samples(bad):
    with pytest.raises(ValueError, match="max_samples"):
        DynamicsRecorder(gym.make("highway-fast-v0"), max_samples=bad)
