"""Tests of envcomplex.sim.phone: the info file of a known track."""

from __future__ import annotations

import numpy as np
import pytest

from envcomplex.data.bdd import G_MPS2
from envcomplex.sim.phone import PhoneModel, Track, phone_info


def test_phone_info_is_seeded_and_consistent() -> None:
    t = np.arange(0, 121) / 15
    track = Track(t, 25 * t, 0 * t, 0 * t, 0 * t + 25.0, np.tile([0.0, 25.0, 0.0, 0.0], (120, 1)))
    a, _ = phone_info(track, 8.0, np.random.default_rng(1), "x", 0)
    b, _ = phone_info(track, 8.0, np.random.default_rng(1), "x", 0)
    assert a == b
    speeds = [f["speed"] for f in a["locations"] if f["speed"] >= 0]
    assert np.mean(speeds) == pytest.approx(25.0, abs=0.1)
    courses = [f["course"] for f in a["locations"] if f["course"] >= 0]
    assert np.median(courses) == pytest.approx(90.0, abs=3)  # along +x: east
    with pytest.raises(ValueError, match="duration_s"):
        phone_info(track, 9.0, np.random.default_rng(1), "x", 0)


def test_a_left_turn_reads_as_a_left_turn() -> None:
    """highway-env's heading decreasing is a left turn in the real world: the phone's gyro
    about its upward axis is positive and its accelerometer sees the force to the left."""
    t = np.arange(0, 121) / 15
    yaw_sim = -0.2  # [rad/s] highway-env's sign: negative turns left
    a_y_sim = 20.0 * yaw_sim  # [m/s²] centripetal, highway-env's sign
    dyn = np.tile([0.0, 20.0, a_y_sim, yaw_sim], (120, 1))
    track = Track(t, 20 * t, 0 * t, yaw_sim * t, 0 * t + 20.0, dyn)
    model = PhoneModel(
        accel_noise_g=(0.0, 0.0), accel_bias_g=0.0, gyro_noise_rad_s=(0.0, 0.0), gyro_bias_rad_s=0.0
    )
    info, truth = phone_info(track, 8.0, np.random.default_rng(0), "x", 0, model)
    mount = np.array(truth["mount"])  # phone = mount @ vehicle (x forward, y left, z up)
    gyro = np.array([[g["x"], g["y"], g["z"]] for g in info["gyro"]]).mean(0)
    accel = np.array([[a["x"], a["y"], a["z"]] for a in info["accelerometer"]]).mean(0)
    vehicle_rate = mount.T @ gyro
    np.testing.assert_allclose(vehicle_rate, [0, 0, 0.2], atol=1e-3)
    specific_force = -(mount.T @ accel) * G_MPS2  # the phone reads -force / g
    np.testing.assert_allclose(specific_force, [0, 4.0, G_MPS2], atol=0.02)


def test_bad_phone_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="accel_bias_g"):
        PhoneModel(accel_bias_g=-1)
    with pytest.raises(ValueError, match="imu_hz"):
        PhoneModel(imu_hz=0)
    with pytest.raises(ValueError, match="gps_invalid_share"):
        PhoneModel(gps_invalid_share=0.7)
