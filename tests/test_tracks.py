"""Tests of envcomplex.data.tracks: the generic dynamics CSV, info tracks, files beside."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from envcomplex.data.bdd import dynamics, estimate_frame, read_info
from envcomplex.data.synthetic import synthetic_info
from envcomplex.data.tracks import (
    CsvTrack,
    DynamicsError,
    EmptyDynamicsError,
    InfoTrack,
    dynamics_beside,
    read_dynamics_csv,
    read_track,
)

HEADER = "t_s,speed_mps,a_x_mps2,a_y_mps2,yaw_rate_radps"


def _write(path, text: str):
    path.write_text(text)
    return path


def test_units_are_converted_to_si_and_extra_columns_ignored(tmp_path) -> None:
    path = _write(
        tmp_path / "d.csv",
        "# a comment\nlat,t_ms,speed_mph,a_x_g,a_y_g,yaw_rate_degps\n"
        "40.7,0,10,0.5,-0.25,90\n40.7,1000,20,0,0,-45\n",
    )
    track = read_dynamics_csv(path)
    np.testing.assert_allclose(track.t_s, [0.0, 1.0])
    np.testing.assert_allclose(  # [a_x, v, a_y, yaw_rate]
        track.values,
        [[0.5 * 9.80665, 4.4704, -0.25 * 9.80665, math.pi / 2], [0, 8.9408, 0, -math.pi / 4]],
    )
    assert track.source == "csv"


def test_windows_are_step_means_or_interpolated(tmp_path) -> None:
    t = 0.005 + np.arange(1000) * 0.01  # 100 Hz: each 0.1 s step averages its 10
    rows = [f"{ti:.3f},{ti:.3f},{2 * ti:.3f},0,0" for ti in t]
    fast = read_dynamics_csv(_write(tmp_path / "fast.csv", HEADER + "\n" + "\n".join(rows)))
    dyn = fast.window(2.0, 6.0, 10.0)
    assert dyn.shape == (40, 4) and dyn.dtype == np.float32
    centres = 2.0 + np.arange(40) * 0.1 + 0.05  # the mean time of each step's samples
    np.testing.assert_allclose(dyn[:, 1], centres, atol=1e-4)
    np.testing.assert_allclose(dyn[:, 0], 2 * centres, atol=1e-4)
    slow = read_dynamics_csv(  # 1 Hz, GPS-like: most steps hold no sample
        _write(
            tmp_path / "slow.csv", HEADER + "\n" + "\n".join(f"{k},{k},0,0,0" for k in range(11))
        )
    )
    np.testing.assert_allclose(slow.window(2.0, 6.0, 10.0)[1:10, 1], 2.15 + 0.1 * np.arange(9))


def test_a_window_the_samples_do_not_cover_is_named(tmp_path) -> None:
    track = read_dynamics_csv(_write(tmp_path / "d.csv", f"{HEADER}\n2,1,0,0,0\n9,1,0,0,0\n"))
    with pytest.raises(
        DynamicsError, match=r"d.csv: samples cover 2.00..9.00 s, the window is 0..4 s"
    ):
        track.window(0.0, 4.0, 10.0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty"),
        (
            "t_s,speed_mps,a_x_mps2,a_y_mps2\n0,1,0,0\n1,1,0,0\n",
            r"d.csv:1: no yaw_rate column \(yaw_rate_radps or yaw_rate_degps\)",
        ),
        ("t_s,speed_kph,a_x_mps2,a_y_mps2,yaw_rate_radps\n", "no speed column"),
        (f"{HEADER}\n0,1,0,0,0\n1,fast,0,0,0\n", r"d.csv:3: speed_mps 'fast' is not a number"),
        (f"{HEADER}\n0,1,0,0,0\n1,nan,0,0,0\n", "speed_mps 'nan' is not finite"),
        (f"{HEADER}\n0,1,0,0,0\n1,1,0,0\n", "d.csv:3: 4 fields, the header has 5"),
        (
            f"{HEADER}\n0,1,0,0,0\n0,1,0,0,0\n",
            r"d.csv:3: time 0 s does not increase \(line 2: 0 s\)",
        ),
        (f"{HEADER}\n0,1,0,0,0\n", "1 row"),
    ],
)
def test_bad_csv_files_are_named_with_the_line(tmp_path, text, message) -> None:
    with pytest.raises(DynamicsError, match=message):
        read_dynamics_csv(_write(tmp_path / "d.csv", text))


def test_an_info_track_is_the_info_paths_dynamics(tmp_path) -> None:
    path = _write(tmp_path / "v.json", json.dumps(synthetic_info(12.0, seed=3)))
    track = read_track(path)
    assert isinstance(track, InfoTrack) and track.source == "info" and track.path == str(path)
    info = read_info(path)
    np.testing.assert_allclose(
        track.window(4, 8, 10), dynamics(info, 4, 8, 10, estimate_frame(info))
    )
    with pytest.raises(DynamicsError, match="v.json: field 'locations.*0 valid speeds"):
        track.window(30, 34, 10)


def test_empty_and_timelapse_info_files(tmp_path) -> None:
    with pytest.raises(EmptyDynamicsError, match="empty"):
        read_track(_write(tmp_path / "e.json", ""))
    lapse = {**synthetic_info(6.0), "timelapse": True}
    with pytest.raises(DynamicsError, match="timelapse") as caught:
        read_track(_write(tmp_path / "t.json", json.dumps(lapse)))
    assert not isinstance(caught.value, EmptyDynamicsError)


def test_the_file_beside_a_video(tmp_path) -> None:
    video = tmp_path / "drive.mp4"
    assert dynamics_beside(video) is None
    csv_path = _write(tmp_path / "drive.dynamics.csv", "")
    assert dynamics_beside(video) == csv_path
    info = _write(tmp_path / "drive.json", "{}")
    assert dynamics_beside(video) == info  # an info file comes first
    assert isinstance(
        read_dynamics_csv(_write(tmp_path / "ok.csv", f"{HEADER}\n0,1,0,0,0\n1,1,0,0,0\n")),
        CsvTrack,
    )
