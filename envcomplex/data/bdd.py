"""BDD100K on disk: the folder layout, the GPS/IMU ``info`` files, and vehicle dynamics.

Layout (any split: ``train``, ``val``, ``test``)::

    ROOT/videos/<split>/<name>.mov      or  ROOT/videos/100k/<split>/<name>.mov
    ROOT/info/<split>/<name>.json       or  ROOT/info/100k/<split>/<name>.json

:func:`find_videos` pairs each video (named by its file stem) with its info file or None.
:func:`read_info` checks every field of an info file (``startTime``/``endTime`` in ms,
``locations`` at about 1 Hz, ``accelerometer`` in g and ``gyro`` in rad/s at about 50 Hz,
in the phone's axes) and raises :class:`BDDFormatError` naming the file and the field.

Phones sit differently in every car, so :func:`estimate_frame` finds the vehicle frame per
video: *up* from the mean accelerometer vector (times ``accel_sign``, -1 for BDD100K's
phones), *forward* as the horizontal direction whose acceleration best fits the GPS's
``d(speed)/dt`` (the back camera's axis where the car hardly changes speed), *left* as
``up x forward`` (ISO 8855); :func:`dynamics` then gives ``[a_x, v, a_y, yaw_rate]``.
:class:`VehicleFrame` records the method and the fit. The method, the sign's evidence, the
real files' quirks and where it fails: docs/bdd100k.md.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

G_MPS2 = 9.80665  # standard gravity [m/s²]
VIDEO_SUFFIXES = (".mov", ".mp4")
_STANDSTILL_MPS = 0.3  # GPS speed under which the car counts as standing still [m/s]
_SPEED_MARGIN_S = 2.0  # valid GPS speeds are looked for this far around a window [s]


class BDDFormatError(ValueError):
    """A BDD100K file is missing, malformed or unusable; the message names file and field."""

    def __init__(self, path: str | os.PathLike[str], field: str | None, problem: str) -> None:
        self.path = str(path)
        self.field = field
        where = f"{self.path}: field {field!r}" if field else self.path
        super().__init__(f"{where}: {problem}")


class EmptyInfoError(BDDFormatError):
    """An info file that is empty (0 bytes, or a JSON object without fields)."""


@dataclass(frozen=True)
class BDDVideo:
    """One video of the dataset and its info file (``None`` when it has none)."""

    name: str
    split: str
    video_path: Path
    info_path: Path | None


def _layout_dirs(root: Path, kind: str) -> list[tuple[str, Path]]:
    """``(split, folder)`` for ``ROOT/<kind>/<split>`` and ``ROOT/<kind>/100k/<split>``."""
    found = []
    for base in (root / kind, root / kind / "100k"):
        if base.is_dir():
            for sub in sorted(base.iterdir()):
                if sub.is_dir() and not (base == root / kind and sub.name == "100k"):
                    found.append((sub.name, sub))
    return found


def find_videos(
    root: str | os.PathLike[str], splits: Sequence[str] | None = None
) -> list[BDDVideo]:
    """Every video under ``root`` (both layouts), sorted by name, paired with its info file.

    Raises:
        BDDFormatError: ``root`` has no ``videos`` folder, or one name appears twice.
    """
    root = Path(root)
    if not (root / "videos").is_dir():
        raise BDDFormatError(root, None, "no 'videos' folder (expected videos/<split>/*.mov)")
    infos: dict[tuple[str, str], Path] = {}
    for split, folder in _layout_dirs(root, "info"):
        for path in folder.glob("*.json"):
            infos.setdefault((split, path.stem), path)
    videos: dict[str, BDDVideo] = {}
    for split, folder in _layout_dirs(root, "videos"):
        if splits is not None and split not in splits:
            continue
        for path in sorted(folder.iterdir()):
            if path.suffix.lower() not in VIDEO_SUFFIXES or not path.is_file():
                continue
            if path.stem in videos:
                raise BDDFormatError(
                    path, None, f"video name {path.stem!r} also at {videos[path.stem].video_path}"
                )
            videos[path.stem] = BDDVideo(path.stem, split, path, infos.get((split, path.stem)))
    return [videos[name] for name in sorted(videos)]


@dataclass(frozen=True)
class BDDInfo:
    """The content of one info file; times in seconds from ``startTime``.

    Attributes:
        location_t_s, speed_mps, course_deg, latitude_deg, longitude_deg, accuracy_m: the
            GPS fixes (speed and course are -1 where invalid).
        accel_t_s, accel_g: ``(N,)`` and ``(N, 3)`` accelerometer in g, phone axes.
        gyro_t_s, gyro_rad_s: ``(M,)`` and ``(M, 3)`` gyro in rad/s, phone axes.
    """

    path: str
    start_ms: int
    end_ms: int
    ride_id: str
    filename: str
    timelapse: bool
    location_t_s: np.ndarray
    speed_mps: np.ndarray
    course_deg: np.ndarray
    latitude_deg: np.ndarray
    longitude_deg: np.ndarray
    accuracy_m: np.ndarray
    accel_t_s: np.ndarray
    accel_g: np.ndarray
    gyro_t_s: np.ndarray
    gyro_rad_s: np.ndarray

    @property
    def duration_s(self) -> float:
        return (self.end_ms - self.start_ms) / 1000.0

    @property
    def valid_speed(self) -> np.ndarray:
        """Mask of the GPS fixes with a valid speed."""
        return self.speed_mps >= 0


def _number(value: Any, path: Path, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise BDDFormatError(path, field, f"expected a number, got {value!r}")
    if not np.isfinite(value):
        raise BDDFormatError(path, field, f"expected a finite number, got {value!r}")
    return float(value)


def _series(
    data: dict[str, Any],
    key: str,
    fields: Sequence[str],
    path: Path,
    start_ms: float,
    optional: Sequence[str] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """Times (s from start, sorted, unique) and values ``(N, F)`` of a list field.

    ``optional`` fields follow ``fields`` in the columns and are NaN where missing or null.
    """
    items = data.get(key)
    if items is None:
        raise BDDFormatError(path, key, "missing")
    if not isinstance(items, list):
        raise BDDFormatError(path, key, f"expected a list, got {type(items).__name__}")
    times = np.empty(len(items))
    values = np.full((len(items), len(fields) + len(optional)), np.nan)
    for i, item in enumerate(items):
        if not isinstance(item, dict):
            raise BDDFormatError(path, f"{key}[{i}]", f"expected an object, got {item!r}")
        for name in ("timestamp", *fields):
            if name not in item:
                raise BDDFormatError(path, f"{key}[{i}].{name}", "missing")
        times[i] = _number(item["timestamp"], path, f"{key}[{i}].timestamp")
        for j, name in enumerate(fields):
            values[i, j] = _number(item[name], path, f"{key}[{i}].{name}")
        for j, name in enumerate(optional, start=len(fields)):
            if item.get(name) is not None:
                values[i, j] = _number(item[name], path, f"{key}[{i}].{name}")
    order = np.argsort(times, kind="stable")
    times, values = times[order], values[order]
    keep = np.concatenate([[True], np.diff(times) > 0]) if len(times) else np.zeros(0, bool)
    return (times[keep] - start_ms) / 1000.0, values[keep]


def read_info(path: str | os.PathLike[str]) -> BDDInfo:
    """Read and check one BDD100K info file.

    ``locations`` is required; ``accelerometer`` and ``gyro`` may be missing (some files
    lack them), in which case they are empty and :func:`dynamics` refuses the video.

    Raises:
        EmptyInfoError: the file is empty.
        BDDFormatError: the file is missing, not JSON, or a field is missing or malformed.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise BDDFormatError(path, None, f"cannot read: {e}") from None
    if not text.strip():
        raise EmptyInfoError(path, None, "file is empty")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise BDDFormatError(path, None, f"not valid JSON: {e}") from None
    if not isinstance(data, dict):
        raise BDDFormatError(path, None, f"expected a JSON object, got {type(data).__name__}")
    if not data:
        raise EmptyInfoError(path, None, "the JSON object has no fields")
    for key in ("startTime", "endTime"):
        if key not in data:
            raise BDDFormatError(path, key, "missing")
    start_ms = _number(data["startTime"], path, "startTime")
    end_ms = _number(data["endTime"], path, "endTime")
    if end_ms <= start_ms:
        raise BDDFormatError(path, "endTime", f"{end_ms:.0f} is not after startTime {start_ms:.0f}")
    loc_fields = ("speed", "course", "latitude", "longitude")
    loc_t, loc = _series(data, "locations", loc_fields, path, start_ms, optional=("accuracy",))
    imu = {}
    for key in ("accelerometer", "gyro"):
        if data.get(key) is None:
            imu[key] = (np.zeros(0), np.zeros((0, 3)))
        else:
            imu[key] = _series(data, key, ("x", "y", "z"), path, start_ms)
    return BDDInfo(
        path=str(path),
        start_ms=int(start_ms),
        end_ms=int(end_ms),
        ride_id=str(data.get("rideID", "")),
        filename=str(data.get("filename", "")),
        timelapse=bool(data.get("timelapse", False)),
        location_t_s=loc_t,
        speed_mps=loc[:, 0],
        course_deg=loc[:, 1],
        latitude_deg=loc[:, 2],
        longitude_deg=loc[:, 3],
        accuracy_m=loc[:, 4],
        accel_t_s=imu["accelerometer"][0],
        accel_g=imu["accelerometer"][1],
        gyro_t_s=imu["gyro"][0],
        gyro_rad_s=imu["gyro"][1],
    )


@dataclass(frozen=True)
class VehicleFrame:
    """The vehicle's axes in the phone's coordinates, as estimated by :func:`estimate_frame`.

    Attributes:
        forward, left, up: ``(3,)`` unit vectors in phone axes (x forward, y left, z up).
        accel_sign: -1 where the phone reports gravity pointing down (BDD100K), +1 otherwise.
        gyro_bias_rad_s: the yaw-rate offset removed (mean while standing still).
        forward_method: ``"speed-fit"`` or ``"camera-axis"`` (see the module docstring).
        fit_r2, fit_gain: quality of the speed fit (NaN where there was none); a gain near 1
            means the accelerometer agrees with the GPS in scale.
        gravity_g: the mean accelerometer magnitude in g (about 1 for a still mount).
    """

    forward: np.ndarray
    left: np.ndarray
    up: np.ndarray
    accel_sign: float
    gyro_bias_rad_s: float
    forward_method: str
    fit_r2: float
    fit_gain: float
    gravity_g: float

    @property
    def rotation(self) -> np.ndarray:
        """``(3, 3)`` rows forward, left, up: ``rotation @ phone_vector`` is in vehicle axes."""
        return np.stack([self.forward, self.left, self.up])

    def to_json(self) -> dict[str, Any]:
        return {
            "forward": self.forward.round(4).tolist(),
            "up": self.up.round(4).tolist(),
            "forward_method": self.forward_method,
            "fit_r2": None if np.isnan(self.fit_r2) else round(self.fit_r2, 4),
            "gyro_bias_rad_s": round(self.gyro_bias_rad_s, 5),
            "gravity_g": round(self.gravity_g, 4),
        }


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _window_means(
    t: np.ndarray, values: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Mean of ``values`` (N, C) over samples with ``a <= t < b``, per window; and counts."""
    cs = np.concatenate([np.zeros((1, values.shape[1])), np.cumsum(values, axis=0)])
    lo, hi = np.searchsorted(t, a, "left"), np.searchsorted(t, b, "left")
    counts = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        means = (cs[hi] - cs[lo]) / counts[:, None]
    return means, counts


def _valid_speeds(info: BDDInfo) -> tuple[np.ndarray, np.ndarray]:
    ok = info.valid_speed
    return info.location_t_s[ok], info.speed_mps[ok]


def _require_imu(info: BDDInfo, key: str, t: np.ndarray, minimum: int = 10) -> None:
    if len(t) < minimum:
        raise BDDFormatError(info.path, key, f"{len(t)} samples, at least {minimum} needed")


def estimate_frame(info: BDDInfo, accel_sign: float = -1.0, min_r2: float = 0.5) -> VehicleFrame:
    """Estimate the vehicle's axes in the phone's (method and failures: module docstring).

    Raises:
        BDDFormatError: too few IMU samples, no gravity, or neither method finds forward.
    """
    if accel_sign not in (-1.0, 1.0):
        raise ValueError(f"accel_sign must be -1 or +1, got {accel_sign!r}")
    _require_imu(info, "accelerometer", info.accel_t_s)
    mean = info.accel_g.mean(axis=0)
    gravity_g = float(np.linalg.norm(mean))
    if gravity_g < 0.5:
        raise BDDFormatError(
            info.path, "accelerometer", f"mean magnitude {gravity_g:.2f} g: gravity not found"
        )
    up = _unit(accel_sign * mean)
    ref = np.eye(3)[int(np.argmin(np.abs(up)))]
    e1 = _unit(np.cross(up, ref))
    e2 = np.cross(up, e1)

    forward, method, r2, gain = None, "camera-axis", float("nan"), float("nan")
    t_v, v = _valid_speeds(info)
    if len(t_v) >= 2:
        dt = np.diff(t_v)
        keep = (dt > 0.5) & (dt <= 2.5)
        a, b = t_v[:-1][keep], t_v[1:][keep]
        dvdt = (np.diff(v)[keep]) / dt[keep]
        force, counts = _window_means(info.accel_t_s, accel_sign * info.accel_g * G_MPS2, a, b)
        ok = counts > 0
        if ok.sum() >= 5 and dvdt[ok].std() >= 0.2:
            x = np.column_stack([force[ok] @ e1, force[ok] @ e2, np.ones(ok.sum())])
            w, *_ = np.linalg.lstsq(x, dvdt[ok], rcond=None)
            resid = dvdt[ok] - x @ w
            r2 = float(1 - (resid**2).sum() / ((dvdt[ok] - dvdt[ok].mean()) ** 2).sum())
            gain = float(np.hypot(w[0], w[1]))
            if r2 >= min_r2 and 0.5 <= gain <= 2.0:
                forward, method = _unit(w[0] * e1 + w[1] * e2), "speed-fit"
    if forward is None:
        camera = np.array([0.0, 0.0, -1.0])  # the back camera looks along -z of the phone
        horizontal = camera - (camera @ up) * up
        if np.linalg.norm(horizontal) < 0.3:
            raise BDDFormatError(
                info.path,
                "accelerometer",
                "forward axis not found: the speed barely changes and the camera axis is "
                "nearly vertical",
            )
        forward = _unit(horizontal)
    left = np.cross(up, forward)

    bias = 0.0
    if len(info.gyro_t_s) and len(t_v) >= 2:
        still = np.interp(info.gyro_t_s, t_v, v) < _STANDSTILL_MPS
        if still.sum() * np.median(np.diff(info.gyro_t_s)) >= 2.0:
            bias = float((info.gyro_rad_s[still] @ up).mean())
    return VehicleFrame(forward, left, up, accel_sign, bias, method, r2, gain, gravity_g)


def dynamics(
    info: BDDInfo,
    start_s: float,
    end_s: float,
    rate_hz: float = 10.0,
    frame: VehicleFrame | None = None,
) -> np.ndarray:
    """``(T, 4)`` float32 ``[a_x m/s², v m/s, a_y m/s², yaw_rate rad/s]`` over a window.

    ``T = round((end_s - start_s) * rate_hz)``; row ``k`` is the mean over
    ``[start_s + k / rate_hz, start_s + (k + 1) / rate_hz)`` (times from the video start).
    Speed is the GPS speed interpolated linearly over invalid fixes; accelerations and yaw
    rate are in the vehicle frame (``frame``, estimated from ``info`` when not given).

    Raises:
        BDDFormatError: fewer than 2 valid speeds within 2 s of the window, or IMU samples
            that do not cover it.
    """
    if not end_s > start_s or rate_hz <= 0:
        raise ValueError(f"need end_s > start_s and rate_hz > 0, got {start_s}, {end_s}, {rate_hz}")
    n = int(round((end_s - start_s) * rate_hz))
    if n < 1:
        raise ValueError(f"window {start_s}..{end_s} s is shorter than one sample at {rate_hz} Hz")
    frame = frame or estimate_frame(info)
    a = start_s + np.arange(n) / rate_hz
    b = a + 1.0 / rate_hz
    centre = (a + b) / 2

    t_v, v = _valid_speeds(info)
    near = (t_v >= start_s - _SPEED_MARGIN_S) & (t_v <= end_s + _SPEED_MARGIN_S)
    if near.sum() < 2:
        raise BDDFormatError(
            info.path,
            "locations[].speed",
            f"{int(near.sum())} valid speeds within {_SPEED_MARGIN_S:g} s of "
            f"{start_s:g}..{end_s:g} s, at least 2 needed",
        )
    speed = np.interp(centre, t_v, v)

    def project(t: np.ndarray, values: np.ndarray, axes: np.ndarray, key: str) -> np.ndarray:
        _require_imu(info, key, t)
        step = 1.0 / rate_hz
        if t[0] > start_s + step or t[-1] < end_s - step:
            raise BDDFormatError(
                info.path,
                key,
                f"samples cover {t[0]:.2f}..{t[-1]:.2f} s, the window is {start_s:g}..{end_s:g} s",
            )
        projected = values @ axes.T  # (N, k)
        means, counts = _window_means(t, projected, a, b)
        empty = counts == 0
        for j in range(projected.shape[1]):
            means[empty, j] = np.interp(centre[empty], t, projected[:, j])
        return means

    force = project(
        info.accel_t_s,
        frame.accel_sign * info.accel_g * G_MPS2,
        np.stack([frame.forward, frame.left]),
        "accelerometer",
    )
    yaw = project(info.gyro_t_s, info.gyro_rad_s, frame.up[None], "gyro")[:, 0]
    out = np.column_stack([force[:, 0], speed, force[:, 1], yaw - frame.gyro_bias_rad_s])
    return out.astype(np.float32)


__all__ = [
    "G_MPS2",
    "BDDFormatError",
    "BDDInfo",
    "BDDVideo",
    "EmptyInfoError",
    "VehicleFrame",
    "dynamics",
    "estimate_frame",
    "find_videos",
    "read_info",
]
