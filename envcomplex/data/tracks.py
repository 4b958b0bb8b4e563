"""A video's vehicle dynamics as a track, from a BDD100K info file or a generic CSV.

Both give :meth:`DynamicsTrack.window`: ``(T, 4)`` ``[a_x m/s², v m/s, a_y m/s², yaw_rate
rad/s]`` over a window of the video, ``T = round(window * rate_hz)``, row ``k`` the mean
over ``[start + k / rate, start + (k + 1) / rate)`` (times from the video's first frame).

- :class:`InfoTrack`: a BDD100K info file, through :mod:`envcomplex.data.bdd` (the vehicle
  frame estimated from the phone's IMU).
- :class:`CsvTrack`: the generic CSV of :func:`read_dynamics_csv`, for footage logged by
  CAN, a phone app or another dataset's tools. One row per sample at any rate, irregular
  allowed; columns name their unit::

      t_s,speed_mps,a_x_mps2,a_y_mps2,yaw_rate_radps
      0.00,13.42,0.12,-0.05,0.004

  time ``t_s`` or ``t_ms`` (from the video's first frame); speed ``speed_mps``,
  ``speed_kmh`` or ``speed_mph``; ``a_x_mps2`` or ``a_x_g`` (forward positive);
  ``a_y_mps2`` or ``a_y_g`` (left positive); ``yaw_rate_radps`` or ``yaw_rate_degps``
  (counter-clockwise seen from above, a left turn, positive): the axes of ISO 8855, as the
  info path gives them. Other columns are ignored; lines starting with ``#`` are comments.
  Each window is resampled as the info path's accelerometer is: the mean of the samples in
  each step, linear interpolation where a step has none.

:func:`dynamics_beside` finds a video's own file: ``<stem>.json`` (an info file) or
``<stem>.dynamics.csv`` beside it, in that order. Every problem raises
:class:`DynamicsError` (a ValueError) naming the file and the line or field.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from envcomplex.data.bdd import (
    G_MPS2,
    BDDFormatError,
    BDDInfo,
    EmptyInfoError,
    VehicleFrame,
    dynamics,
    estimate_frame,
    read_info,
)

CSV_SUFFIX = ".dynamics.csv"
# channel -> {column name: factor to SI}; the first spelling is the documented default, and
# the channels after time are in the order of a sample's dynamics, [a_x, v, a_y, yaw_rate]
CSV_COLUMNS: dict[str, dict[str, float]] = {
    "t": {"t_s": 1.0, "t_ms": 1e-3},
    "a_x": {"a_x_mps2": 1.0, "a_x_g": G_MPS2},
    "speed": {"speed_mps": 1.0, "speed_kmh": 1 / 3.6, "speed_mph": 0.44704},
    "a_y": {"a_y_mps2": 1.0, "a_y_g": G_MPS2},
    "yaw_rate": {"yaw_rate_radps": 1.0, "yaw_rate_degps": math.pi / 180},
}


class DynamicsError(ValueError):
    """A dynamics file is unusable, or does not cover a window; the message names the file."""


class EmptyDynamicsError(DynamicsError):
    """A dynamics file that holds nothing (an empty BDD100K info file): no dynamics, not a
    broken file."""


class DynamicsTrack:
    """What a source of dynamics offers: windows of ``[a_x, v, a_y, yaw_rate]``.

    Attributes:
        path: the file it came from.
        source: ``"info"`` or ``"csv"``, what the samples record as their dynamics' source.
    """

    path: str
    source: str

    def window(self, start_s: float, end_s: float, rate_hz: float) -> np.ndarray:
        """``(T, 4)`` float32 dynamics of ``[start_s, end_s)``.

        Raises:
            DynamicsError: the track does not cover the window.
        """
        raise NotImplementedError


@dataclass(frozen=True, eq=False)
class InfoTrack(DynamicsTrack):
    """A BDD100K info file and the vehicle frame estimated from it."""

    info: BDDInfo
    frame: VehicleFrame
    source = "info"

    @property
    def path(self) -> str:  # type: ignore[override]
        return self.info.path

    def window(self, start_s: float, end_s: float, rate_hz: float) -> np.ndarray:
        try:
            return dynamics(self.info, start_s, end_s, rate_hz, self.frame)
        except BDDFormatError as e:
            raise DynamicsError(str(e)) from None


@dataclass(frozen=True, eq=False)
class CsvTrack(DynamicsTrack):
    """Samples of a generic dynamics CSV: times ``(N,)`` [s] and values ``(N, 4)`` in SI."""

    path: str  # type: ignore[misc]
    t_s: np.ndarray
    values: np.ndarray
    source = "csv"

    def window(self, start_s: float, end_s: float, rate_hz: float) -> np.ndarray:
        if not end_s > start_s or rate_hz <= 0:
            raise ValueError(f"need end_s > start_s and rate_hz > 0, got {start_s}, {end_s}")
        n = int(round((end_s - start_s) * rate_hz))
        if n < 1:
            raise ValueError(f"window {start_s}..{end_s} s is shorter than one step")
        step = 1.0 / rate_hz
        t = self.t_s
        if t[0] > start_s + step or t[-1] < end_s - step:
            raise DynamicsError(
                f"{self.path}: samples cover {t[0]:.2f}..{t[-1]:.2f} s, the window is "
                f"{start_s:g}..{end_s:g} s"
            )
        a = start_s + np.arange(n) * step
        b = a + step
        lo, hi = np.searchsorted(t, a, "left"), np.searchsorted(t, b, "left")
        sums = np.concatenate([np.zeros((1, 4)), np.cumsum(self.values, axis=0)])
        counts = (hi - lo)[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            out = (sums[hi] - sums[lo]) / counts
        centre = (a + b) / 2
        empty = counts[:, 0] == 0
        for j in range(4):
            out[empty, j] = np.interp(centre[empty], t, self.values[:, j])
        return out.astype(np.float32)


def _column(header: list[str], channel: str, path: Path) -> tuple[str, float]:
    for name, factor in CSV_COLUMNS[channel].items():
        if name in header:
            return name, factor
    raise DynamicsError(
        f"{path}:1: no {channel} column ({' or '.join(CSV_COLUMNS[channel])}); "
        f"the header has {','.join(header) or 'nothing'}"
    )


def read_dynamics_csv(path: str | os.PathLike[str]) -> CsvTrack:
    """Read and check a generic dynamics CSV (the format of the module docstring).

    Raises:
        DynamicsError: the file cannot be read, a column is missing, a value is not a finite
            number, times do not increase, or there are fewer than 2 rows (file and line).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise DynamicsError(f"{path}: cannot read: {e}") from None
    lines = [(k, line) for k, line in enumerate(text.splitlines(), 1) if line.strip()]
    lines = [(k, line) for k, line in lines if not line.lstrip().startswith("#")]
    if not lines:
        raise DynamicsError(f"{path}: empty (a header and at least 2 rows are needed)")
    _, header_text = lines[0]
    header = [h.strip() for h in next(csv.reader(io.StringIO(header_text)))]
    columns = {channel: _column(header, channel, path) for channel in CSV_COLUMNS}
    index = {name: header.index(name) for name, _ in columns.values()}
    rows = []
    for number, line in lines[1:]:
        cells = next(csv.reader(io.StringIO(line)))
        if len(cells) != len(header):
            raise DynamicsError(
                f"{path}:{number}: {len(cells)} fields, the header has {len(header)}"
            )
        row = []
        for name, factor in columns.values():
            cell = cells[index[name]].strip()
            try:
                value = float(cell)
            except ValueError:
                raise DynamicsError(f"{path}:{number}: {name} {cell!r} is not a number") from None
            if not math.isfinite(value):
                raise DynamicsError(f"{path}:{number}: {name} {cell!r} is not finite")
            row.append(value * factor)
        rows.append((number, row))
    if len(rows) < 2:
        raise DynamicsError(f"{path}: {len(rows)} row(s) of samples, at least 2 needed")
    data = np.array([r for _, r in rows], np.float64)
    t = data[:, 0]
    backwards = np.flatnonzero(np.diff(t) <= 0)
    if len(backwards):
        k = int(backwards[0]) + 1
        raise DynamicsError(
            f"{path}:{rows[k][0]}: time {t[k]:g} s does not increase (line {rows[k - 1][0]}: "
            f"{t[k - 1]:g} s)"
        )
    return CsvTrack(str(path), t, data[:, 1:])


def read_track(path: str | os.PathLike[str], accel_sign: float = -1.0) -> DynamicsTrack:
    """The track of an info file (``.json``) or a dynamics CSV (``.csv``).

    Raises:
        EmptyDynamicsError: an empty info file.
        DynamicsError: the file is unusable, or a timelapse info file (whose video time is
            not real time).
    """
    path = Path(path)
    if path.suffix.lower() == ".csv":
        return read_dynamics_csv(path)
    try:
        info = read_info(path)
        if info.timelapse:
            raise BDDFormatError(path, "timelapse", "a timelapse clip: video time is not real time")
        return InfoTrack(info, estimate_frame(info, accel_sign=accel_sign))
    except EmptyInfoError as e:
        raise EmptyDynamicsError(str(e)) from None
    except BDDFormatError as e:
        raise DynamicsError(str(e)) from None


def dynamics_beside(video: str | os.PathLike[str]) -> Path | None:
    """The dynamics file beside ``video``: ``<stem>.json`` (an info file), else
    ``<stem>.dynamics.csv``, else None."""
    video = Path(video)
    for candidate in (video.with_suffix(".json"), video.with_name(video.stem + CSV_SUFFIX)):
        if candidate.is_file():
            return candidate
    return None


__all__ = [
    "CSV_COLUMNS",
    "CSV_SUFFIX",
    "CsvTrack",
    "DynamicsError",
    "DynamicsTrack",
    "EmptyDynamicsError",
    "InfoTrack",
    "dynamics_beside",
    "read_dynamics_csv",
    "read_track",
]
