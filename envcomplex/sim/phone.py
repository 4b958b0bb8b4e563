"""A phone on the dashboard of a simulated car: BDD100K ``info`` files from the ego's track.

BDD100K's GPS/IMU comes from a phone behind the windscreen; :func:`phone_info` makes the
same file from a simulated drive, field for field (:mod:`envcomplex.data.bdd` reads it):

- ``startTime``/``endTime`` [ms since the epoch], ``rideID``, ``filename``, ``timelapse``
  false;
- ``locations``: GPS fixes at 1 Hz (the first 0.9 s before to 1.2 s after the start, as in
  the real files) around :data:`ORIGIN_DEG` with an AR(1) position error of
  ``gps_error_m``, ``speed`` [m/s] with noise, ``course`` [deg from north], ``accuracy``
  [m]; a few fixes are invalid (speed and course -1), as in BDD;
- ``accelerometer`` [g, gravity included] and ``gyro`` [rad/s] at about 50 Hz in the
  phone's axes, with white noise and a constant bias per axis, rounded like the real files.

Frames: highway-env's ``y`` points to the right; the track is mirrored into the real,
right-handed world (east = ``x``, north = ``-y``), so ``a_y`` and ``yaw_rate`` change sign
into ISO 8855 (x forward, y left, z up), which :func:`envcomplex.data.bdd.dynamics` returns.
The phone reads ``-specific force / g`` (BDD's sign), mounted as
:data:`~envcomplex.data.synthetic.DASHCAM_MOUNT` turned by a random yaw, pitch and roll per
video and upside down in half of them. What it is not: docs/simulator.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from envcomplex.data.bdd import G_MPS2
from envcomplex.data.synthetic import DASHCAM_MOUNT

ORIGIN_DEG = (37.8716, -122.2727)  # latitude, longitude of the simulated world's (0, 0)
EARTH_RADIUS_M = 6_371_000.0
BASE_EPOCH_MS = 1_500_000_000_000  # startTime of video 0 (mid-July 2017, like BDD100K)


@dataclass(frozen=True)
class PhoneModel:
    """The phone's sensors and mounting; each video draws its own values from these ranges.

    The defaults follow the eight real BDD100K info files: per-sample accelerometer spread
    0.02..0.07 g and gyro spread 0.01..0.09 rad/s while driving, GPS accuracy 10 m.
    """

    imu_hz: float = 50.0  # [Hz]
    imu_jitter_ms: float = 1.0  # std of the sample-time jitter [ms]
    accel_noise_g: tuple[float, float] = (0.02, 0.06)  # white noise std range [g]
    accel_bias_g: float = 0.01  # std of the constant bias per axis [g]
    gyro_noise_rad_s: tuple[float, float] = (0.01, 0.04)  # white noise std range [rad/s]
    gyro_bias_rad_s: float = 0.005  # std of the constant bias per axis [rad/s]
    mount_yaw_deg: float = 6.0  # mounting angles drawn uniformly within +-these [deg]
    mount_pitch_deg: float = 12.0
    mount_roll_deg: float = 6.0
    gps_error_m: float = 3.0  # std of the position error [m]
    gps_speed_noise_mps: float = 0.1  # [m/s]
    gps_course_noise_deg: float = 1.0  # [deg]
    gps_invalid_share: float = 0.02  # fixes with speed and course -1
    accuracy_m: float = 10.0  # the reported accuracy [m]

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if not all(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0 for v in values):
                raise ValueError(f"PhoneModel.{f.name} must be finite and >= 0, got {value!r}")
        if self.imu_hz <= 0:
            raise ValueError(f"PhoneModel.imu_hz must be > 0, got {self.imu_hz}")
        if self.gps_invalid_share >= 0.5:
            raise ValueError(
                f"PhoneModel.gps_invalid_share must be < 0.5, got {self.gps_invalid_share}"
            )


@dataclass(frozen=True)
class Track:
    """The ego's state at every simulation step, in highway-env's frame.

    Attributes:
        t_s: ``(K + 1,)`` times from the start [s], ``t_s[0] = 0`` (the reset).
        x_m, y_m, heading_rad, speed_mps: ``(K + 1,)`` the state at those times.
        dynamics: ``(K, 4)`` ``[a_x, v, a_y, yaw_rate]`` of each step (the recorder's, sign
            to the right), constant over ``(t_s[k], t_s[k + 1]]``.
    """

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    speed_mps: np.ndarray
    dynamics: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.t_s)
        for name in ("x_m", "y_m", "heading_rad", "speed_mps"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"Track.{name} has {len(getattr(self, name))} values, t_s has {n}")
        if self.dynamics.shape != (n - 1, 4):
            raise ValueError(f"Track.dynamics must be ({n - 1}, 4), got {self.dynamics.shape}")


def _rotation(axis: int, angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    i, j = [k for k in range(3) if k != axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def random_mount(rng: np.random.Generator, model: PhoneModel) -> np.ndarray:
    """``(3, 3)`` phone-from-vehicle rotation: ``phone = mount @ vehicle`` (ISO axes)."""
    yaw, pitch, roll = (
        math.radians(rng.uniform(-a, a))
        for a in (model.mount_yaw_deg, model.mount_pitch_deg, model.mount_roll_deg)
    )
    turn = _rotation(2, yaw) @ _rotation(1, pitch) @ _rotation(0, roll)  # in vehicle axes
    flip = np.diag([-1.0, -1.0, 1.0]) if rng.random() < 0.5 else np.eye(3)  # about phone z
    return flip @ DASHCAM_MOUNT @ turn


def _step_index(track: Track, t: np.ndarray) -> np.ndarray:
    """Index into ``track.dynamics`` of the step that covers each time ``t``."""
    k = np.searchsorted(track.t_s, t, side="left") - 1
    return np.clip(k, 0, len(track.dynamics) - 1)


def _imu_times(rng: np.random.Generator, duration_s: float, model: PhoneModel) -> np.ndarray:
    period_s = 1.0 / model.imu_hz
    t = rng.uniform(0, period_s) + np.arange(0.0, duration_s, period_s)
    t = t + rng.normal(0, model.imu_jitter_ms / 1000.0, len(t))
    return np.sort(t[(t >= 0) & (t < duration_s)])


@dataclass(frozen=True)
class _Sensors:
    """What one video's phone drew: its mounting and its IMU's noise and biases."""

    mount: np.ndarray  # (3, 3) phone-from-vehicle rotation
    accel_noise_g: float
    gyro_noise_rad_s: float
    accel_bias_g: np.ndarray  # (3,)
    gyro_bias_rad_s: np.ndarray  # (3,)

    @classmethod
    def draw(cls, rng: np.random.Generator, model: PhoneModel) -> _Sensors:
        mount = random_mount(rng, model)
        accel_noise = rng.uniform(*model.accel_noise_g)
        gyro_noise = rng.uniform(*model.gyro_noise_rad_s)
        accel_bias = rng.normal(0, model.accel_bias_g, 3)
        gyro_bias = rng.normal(0, model.gyro_bias_rad_s, 3)
        return cls(mount, accel_noise, gyro_noise, accel_bias, gyro_bias)


def _imu_readings(
    track: Track, t_imu: np.ndarray, sensors: _Sensors, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """``(N, 3)`` accelerometer [g, BDD's sign] and gyro [rad/s] readings at ``t_imu``, in
    the phone's axes, with the sensors' biases and noise."""
    mount = sensors.mount
    step = track.dynamics[_step_index(track, t_imu)]  # (N, 4) right-positive
    force = np.column_stack([step[:, 0], -step[:, 2], np.full(len(t_imu), G_MPS2)])  # ISO
    noise = rng.normal(0, sensors.accel_noise_g, force.shape)
    accel = -(force @ mount.T) / G_MPS2 + sensors.accel_bias_g + noise
    rate = np.column_stack([np.zeros(len(t_imu)), np.zeros(len(t_imu)), -step[:, 3]])
    gyro = (
        rate @ mount.T
        + sensors.gyro_bias_rad_s
        + rng.normal(0, sensors.gyro_noise_rad_s, rate.shape)
    )
    return accel, gyro


def _stamps(t: np.ndarray, start_ms: int) -> np.ndarray:
    """Times ``t`` [s from the start] as ms since the epoch."""
    return start_ms + np.round(t * 1000.0).astype(np.int64)


def _gps_locations(
    track: Track, duration_s: float, rng: np.random.Generator, model: PhoneModel, start_ms: int
) -> tuple[list[dict[str, Any]], float]:
    """The info file's ``locations`` (1 Hz fixes, the first ``offset_s`` from the start)
    and ``offset_s``."""
    offset_s = rng.uniform(-0.9, 1.2)
    t_gps = offset_s + np.arange(0.0, duration_s + 1.0, 1.0)
    t_gps = t_gps[t_gps <= duration_s + 0.5]
    east = np.interp(t_gps, track.t_s, track.x_m)
    north = -np.interp(t_gps, track.t_s, track.y_m)
    error = np.zeros((len(t_gps), 2))
    e = rng.normal(0, model.gps_error_m, 2)
    for i in range(len(t_gps)):  # AR(1): GPS errors drift rather than jump
        error[i] = e
        e = 0.8 * e + 0.6 * rng.normal(0, model.gps_error_m, 2)
    lat0 = math.radians(ORIGIN_DEG[0])
    latitude = ORIGIN_DEG[0] + np.degrees((north + error[:, 1]) / EARTH_RADIUS_M)
    longitude = ORIGIN_DEG[1] + np.degrees((east + error[:, 0]) / (EARTH_RADIUS_M * math.cos(lat0)))
    speed = np.interp(t_gps, track.t_s, track.speed_mps)
    speed = np.maximum(speed + rng.normal(0, model.gps_speed_noise_mps, len(t_gps)), 0.0)
    heading_iso = -np.interp(t_gps, track.t_s, np.unwrap(track.heading_rad))
    course = (
        90.0 - np.degrees(heading_iso) + rng.normal(0, model.gps_course_noise_deg, len(t_gps))
    ) % 360
    invalid = rng.random(len(t_gps)) < model.gps_invalid_share
    stamps = _stamps(t_gps, start_ms)
    locations = [
        {
            "timestamp": int(ts),
            "latitude": float(la),
            "longitude": float(lo),
            "speed": -1.0 if bad else round(float(v), 3),
            "course": -1.0 if bad else round(float(c), 3),
            "accuracy": model.accuracy_m,
        }
        for ts, la, lo, v, c, bad in zip(stamps, latitude, longitude, speed, course, invalid)
    ]
    return locations, offset_s


def _imu_records(t: np.ndarray, xyz: np.ndarray, decimals: int, start_ms: int) -> list[dict]:
    """The info file's ``accelerometer`` or ``gyro`` list: readings rounded to ``decimals``."""
    xyz = np.round(xyz, decimals)
    return [
        {"timestamp": int(ts), "x": float(x), "y": float(y), "z": float(z)}
        for ts, (x, y, z) in zip(_stamps(t, start_ms), xyz)
    ]


def phone_info(
    track: Track,
    duration_s: float,
    rng: np.random.Generator,
    name: str,
    start_ms: int,
    model: PhoneModel | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The BDD100K info dict of ``track``'s first ``duration_s``, and what was drawn.

    Returns:
        ``(info, truth)``: the info file's content, and the mount and noise levels drawn
        (``mount`` as nested lists, ``accel_noise_g``, ``gyro_noise_rad_s``, biases).
    """
    model = model or PhoneModel()
    if not 0 < duration_s <= track.t_s[-1] + 1e-9:
        raise ValueError(f"duration_s {duration_s} is outside the track (0..{track.t_s[-1]:.2f} s)")
    sensors = _Sensors.draw(rng, model)
    t_imu = _imu_times(rng, duration_s, model)
    accel, gyro = _imu_readings(track, t_imu, sensors, rng)
    locations, offset_s = _gps_locations(track, duration_s, rng, model, start_ms)
    info = {
        "startTime": int(start_ms),
        "endTime": int(start_ms + round(duration_s * 1000)),
        "rideID": "".join(rng.choice(list("0123456789abcdef"), 32)),
        "filename": f"{name}.mov",
        "timelapse": False,
        "locations": locations,
        "accelerometer": _imu_records(t_imu, accel, 3, start_ms),
        "gyro": _imu_records(t_imu, gyro, 4, start_ms),
    }
    truth = {
        "mount": sensors.mount.round(6).tolist(),
        "accel_noise_g": sensors.accel_noise_g,
        "gyro_noise_rad_s": sensors.gyro_noise_rad_s,
        "accel_bias_g": sensors.accel_bias_g.tolist(),
        "gyro_bias_rad_s": sensors.gyro_bias_rad_s.tolist(),
        "gps_offset_s": offset_s,
    }
    return info, truth


__all__ = ["BASE_EPOCH_MS", "ORIGIN_DEG", "PhoneModel", "Track", "phone_info", "random_mount"]
