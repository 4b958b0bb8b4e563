"""Synthetic BDD100K-like inputs with known truth: dashcam videos and GPS/IMU info files.

For tests and benchmarks: :func:`write_video` writes a video whose frames carry their own
index (two grey patches, :func:`frame_index_of` reads it back), and :func:`synthetic_info`
the info file of a car with known speed, yaw rate and accelerations, as a phone mounted in
a known orientation would record it.
"""

from __future__ import annotations

import math
import os
import struct
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from envcomplex.data.bdd import G_MPS2

# Vehicle axes (forward, left, up) -> a landscape phone whose back camera looks ahead:
# forward is the phone's -z, left its +y, up its +x (the usual BDD100K mount).
DASHCAM_MOUNT = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
_PATCH = 16  # side of the index patches [px]
_STEP = 6  # grey levels per index step


def _index_levels(i: int) -> tuple[int, int]:
    return (i % 40) * _STEP, (i // 40) * _STEP


def frame_index_of(frame: np.ndarray) -> int:
    """The index :func:`write_video` drew into ``frame`` (valid up to 1599)."""
    low = float(frame[2 : _PATCH - 2, 2 : _PATCH - 2].mean())
    high = float(frame[2 : _PATCH - 2, _PATCH + 2 : 2 * _PATCH - 2].mean())
    return int(round(low / _STEP)) + 40 * int(round(high / _STEP))


def write_video(
    path: str | os.PathLike[str],
    duration_s: float,
    fps: float = 30.0,
    size: tuple[int, int] = (128, 72),
    seed: int = 0,
) -> Path:
    """Write an ``mp4v`` video of ``size`` (W, H) with moving boxes and the frame index."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    w, h = size
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    background = np.stack(
        [xx * 150 / w + 40, yy * 120 / h + 60, (xx + yy) * 80 / (w + h) + 80], axis=-1
    )
    texture = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), 3)
    background = (background + texture[..., None] * 40).astype(np.uint8)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    if not writer.isOpened():
        raise OSError(f"OpenCV cannot write {path}")
    box_w, box_h = max(w // 10, 4), max(h // 10, 4)
    try:
        for i in range(int(round(duration_s * fps))):
            frame = np.roll(background, 2 * i, axis=1)
            for k in range(6):
                x = (i * (3 + k) + k * w // 6) % max(w - box_w, 1)
                y = (h // 3 + k * h // 12) % max(h - box_h, 1)
                cv2.rectangle(
                    frame, (x, y), (x + box_w, y + box_h), (30 * k, 200, 250 - 30 * k), -1
                )
            low, high = _index_levels(i)
            frame[:_PATCH, :_PATCH] = low
            frame[:_PATCH, _PATCH : 2 * _PATCH] = high
            writer.write(frame)
    finally:
        writer.release()
    return path


def write_tiny_darknet(
    folder: str | os.PathLike[str],
    names: tuple[str, ...] = ("person", "car", "dog"),
    box_cells: float | None = None,
    class_index: int = 1,
    seed: int = 0,
) -> dict[str, str]:
    """Write a tiny Darknet YOLO network (``net.cfg``, ``net.weights``, ``net.names``).

    Two convolutions (the first batch-normalised, stride 2) and a one-anchor YOLO layer:
    an input of ``S`` px gives an ``S/2 x S/2`` grid. With ``box_cells=None`` all weights
    are random. Otherwise the last convolution's weights are zero and its biases make
    every cell predict a box of ``box_cells`` cells centred on it, objectness
    ``sigmoid(3)``, class ``class_index`` at ``sigmoid(3)`` and the others at
    ``sigmoid(-3)``: a network whose output is known exactly.

    Returns:
        The ``cfg``, ``weights`` and ``names`` paths, as the ``darknet`` backend takes them.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    n_out, hidden, anchor = 5 + len(names), 4, 8
    (folder / "net.cfg").write_text(
        "[net]\nbatch=1\nwidth=32\nheight=32\nchannels=3\n\n"
        f"[convolutional]\nbatch_normalize=1\nfilters={hidden}\nsize=3\nstride=2\npad=1\n"
        "activation=leaky\n\n"
        f"[convolutional]\nsize=1\nstride=1\npad=1\nfilters={n_out}\nactivation=linear\n\n"
        f"[yolo]\nmask=0\nanchors={anchor},{anchor}\nclasses={len(names)}\nnum=1\n"
    )
    (folder / "net.names").write_text("\n".join(names) + "\n")
    rng = np.random.default_rng(seed)
    with open(folder / "net.weights", "wb") as f:
        np.array([0, 2, 0], np.int32).tofile(f)  # major, minor, revision
        np.array([0], np.int64).tofile(f)  # images seen
        for values in (np.zeros(hidden), np.ones(hidden), np.zeros(hidden), np.ones(hidden)):
            values.astype(np.float32).tofile(f)  # biases, scales, rolling mean, variance
        rng.normal(0, 0.5, (hidden, 3, 3, 3)).astype(np.float32).tofile(f)
        if box_cells is None:
            rng.normal(0, 1.0, n_out).astype(np.float32).tofile(f)
            rng.normal(0, 1.0, (n_out, hidden)).astype(np.float32).tofile(f)
        else:
            # one cell is 2 input px; the anchor is `anchor` px: w = exp(tw) * anchor / S
            tw = math.log(box_cells * 2 / anchor)
            biases = [0.0, 0.0, tw, tw, 3.0] + [
                3.0 if c == class_index else -3.0 for c in range(len(names))
            ]
            np.array(biases, np.float32).tofile(f)
            np.zeros((n_out, hidden), np.float32).tofile(f)
    return {
        k: str(folder / f"net.{e}")
        for k, e in (("cfg", "cfg"), ("weights", "weights"), ("names", "names"))
    }


def tag_rotation(path: str | os.PathLike[str], degrees: int = 90) -> Path:
    """Set the display rotation of a ``.mov`` written by :func:`write_video`, in place.

    Rewrites the 3x3 matrix of the first track header (``tkhd``), as phones do for videos
    shot sideways; players and OpenCV then show the frames turned by ``degrees`` clockwise.
    """
    if degrees not in (0, 90, 180, 270):
        raise ValueError(f"degrees must be 0, 90, 180 or 270, got {degrees}")
    path = Path(path)
    data = bytearray(path.read_bytes())
    at = data.find(b"tkhd")
    if at < 0 or data[at + 4] != 0:
        raise ValueError(f"{path}: no version-0 track header to tag")
    one = 1 << 16  # 16.16 fixed point
    cos, sin = {0: (1, 0), 90: (0, 1), 180: (-1, 0), 270: (0, -1)}[degrees]
    matrix = (cos * one, sin * one, 0, -sin * one, cos * one, 0, 0, 0, 1 << 30)
    offset = at + 4 + 40  # type, then version/flags, times, track id, duration, layer...
    data[offset : offset + 36] = struct.pack(">9i", *matrix)
    path.write_bytes(bytes(data))
    return path


def vehicle_motion(t_s: np.ndarray) -> dict[str, np.ndarray]:
    """The synthetic car: speed, acceleration, yaw rate and heading at times ``t_s``."""
    v = 8.0 + 3.0 * np.sin(2 * np.pi * t_s / 12.0)  # m/s
    a_x = 3.0 * 2 * np.pi / 12.0 * np.cos(2 * np.pi * t_s / 12.0)  # m/s²
    yaw = 0.2 * np.sin(2 * np.pi * t_s / 15.0)  # rad/s, positive to the left
    heading = 0.2 * 15.0 / (2 * np.pi) * (1 - np.cos(2 * np.pi * t_s / 15.0))  # rad, CCW
    return {"v": v, "a_x": a_x, "a_y": v * yaw, "yaw_rate": yaw, "heading": heading}


def synthetic_info(
    duration_s: float = 40.0,
    mount: np.ndarray = DASHCAM_MOUNT,
    accel_sign: float = -1.0,
    imu_hz: float = 50.0,
    gps_offset_s: float = 0.4,
    noise: float = 0.01,
    seed: int = 0,
) -> dict[str, Any]:
    """A BDD100K info dict of the car of :func:`vehicle_motion`, seen by a phone in ``mount``.

    ``mount`` maps vehicle axes to phone axes (``phone = mount @ vehicle``). The phone
    reports ``accel_sign * specific force`` in g, like BDD100K's (-1), and the gyro in
    rad/s; GPS fixes are at 1 Hz starting ``gps_offset_s`` after the start.
    """
    rng = np.random.default_rng(seed)
    start_ms = 1_490_000_000_000
    t_imu = np.arange(0.01, duration_s, 1.0 / imu_hz)
    m = vehicle_motion(t_imu)
    force = np.stack([m["a_x"], m["a_y"], np.full_like(t_imu, G_MPS2)], axis=1) @ mount.T
    accel = accel_sign * force / G_MPS2 + rng.normal(0, noise, force.shape)
    gyro = np.stack([0 * t_imu, 0 * t_imu, m["yaw_rate"]], axis=1) @ mount.T
    gyro += rng.normal(0, noise, gyro.shape)
    t_gps = np.arange(gps_offset_s, duration_s, 1.0)
    g = vehicle_motion(t_gps)
    course = (90.0 - np.degrees(g["heading"])) % 360  # clockwise from north, starting east
    locations = [
        {
            "timestamp": int(start_ms + 1000 * t),
            "speed": float(v),
            "course": float(c),
            "latitude": 40.7 + 1e-5 * k,
            "longitude": -73.9,
            "accuracy": 10.0,
        }
        for k, (t, v, c) in enumerate(zip(t_gps, g["v"], course))
    ]

    def imu(t: np.ndarray, xyz: np.ndarray) -> list[dict[str, float]]:
        return [
            {"timestamp": int(start_ms + 1000 * ti), "x": float(x), "y": float(y), "z": float(z)}
            for ti, (x, y, z) in zip(t, xyz)
        ]

    return {
        "startTime": start_ms,
        "endTime": start_ms + int(math.ceil(duration_s * 1000)),
        "rideID": "synthetic",
        "filename": "synthetic.mov",
        "timelapse": False,
        "locations": locations,
        "accelerometer": imu(t_imu, accel),
        "gyro": imu(t_imu, gyro),
    }


__all__ = [
    "DASHCAM_MOUNT",
    "frame_index_of",
    "synthetic_info",
    "tag_rotation",
    "vehicle_motion",
    "write_tiny_darknet",
    "write_video",
]
