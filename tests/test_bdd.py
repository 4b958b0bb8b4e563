"""Tests of envcomplex.data.bdd on the real BDD100K info files and on broken inputs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from envcomplex.data.bdd import (
    BDDFormatError,
    EmptyInfoError,
    dynamics,
    estimate_frame,
    find_videos,
    read_info,
)
from envcomplex.data.synthetic import DASHCAM_MOUNT, synthetic_info, vehicle_motion

TURNING = "06d501fd-a9ffc960"  # a right turn of about 94 degrees at 30..36 s
STANDING = "06d54ae6-76749641"  # stands still for most of the clip


def _rotation(seed: int) -> np.ndarray:
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _write(tmp_path: Path, data, name: str = "x.json") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def test_read_info_real_files(bdd_info_dir: Path) -> None:
    files = sorted(bdd_info_dir.glob("*.json"))
    assert len(files) == 8
    durations = []
    for path in files:
        info = read_info(path)
        durations.append(info.duration_s)
        assert info.accel_g.shape == (len(info.accel_t_s), 3) and len(info.accel_t_s) > 900
        assert np.all(np.diff(info.accel_t_s) > 0) and np.all(np.diff(info.location_t_s) > 0)
        assert 0.9 < np.median(np.diff(info.location_t_s)) < 1.1  # GPS at 1 Hz
        assert 0.015 < np.median(np.diff(info.gyro_t_s)) < 0.025  # IMU at 50 Hz
        assert info.filename.endswith(".mov") and not info.timelapse
    assert sorted(round(d / 20) for d in durations) == [1, 1, 2, 2, 2, 2, 2, 2]  # 20 s and 40 s


def test_first_fix_seconds_after_start_is_held(bdd_info_dir: Path) -> None:
    info = read_info(bdd_info_dir / "06d54ae6-bf7ed032.json")
    assert info.location_t_s[0] > 3.0  # the quirk: no GPS in the first 3 s
    d = dynamics(info, 0.0, 4.0)
    assert d.shape == (40, 4) and d.dtype == np.float32
    np.testing.assert_allclose(d[:30, 1], info.speed_mps[0], rtol=1e-5)


def test_frame_fit_agrees_with_the_camera_axis(bdd_info_dir: Path) -> None:
    """Two independent estimates of forward: the speed fit, and the back camera's axis."""
    fitted = 0
    for path in sorted(bdd_info_dir.glob("*.json")):
        info = read_info(path)
        frame = estimate_frame(info)
        np.testing.assert_allclose(frame.rotation @ frame.rotation.T, np.eye(3), atol=1e-6)
        assert 0.95 < frame.gravity_g < 1.05
        if frame.forward_method == "speed-fit" and frame.fit_r2 > 0.8:
            fitted += 1
            assert 0.6 < frame.fit_gain < 1.5, path.name
            camera = np.array([0.0, 0.0, -1.0])
            assert frame.forward @ camera > 0.7, path.name
            d = dynamics(info, 0.0, 4 * (info.duration_s // 4), frame=frame)
            dv = np.gradient(d[:, 1], 0.1)
            assert np.corrcoef(d[:, 0], dv)[0, 1] > 0.6, path.name
    assert fitted >= 5


def test_standing_car_falls_back_to_camera_axis(bdd_info_dir: Path) -> None:
    frame = estimate_frame(read_info(bdd_info_dir / f"{STANDING}.json"))
    assert frame.forward_method == "camera-axis" and np.isnan(frame.fit_r2)
    assert frame.forward @ np.array([0.0, 0.0, -1.0]) > 0.99
    assert frame.gyro_bias_rad_s != 0.0  # measured while standing still


def test_yaw_rate_follows_the_gps_course_through_a_turn(bdd_info_dir: Path) -> None:
    info = read_info(bdd_info_dir / f"{TURNING}.json")
    d = dynamics(info, 0.0, 40.0)
    course_change = np.radians(info.course_deg[-1] - info.course_deg[0])  # clockwise
    assert course_change > np.radians(80)  # a right turn...
    yaw_change = d[:, 3].sum() / 10.0
    assert abs(yaw_change + course_change) < np.radians(20)  # ...is negative yaw (ISO 8855)
    assert d[250:, 3].min() < -0.2  # the turn is in the last 15 s


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_frame_recovers_known_dynamics_under_any_mount(tmp_path: Path, seed: int) -> None:
    mount = DASHCAM_MOUNT if seed == 0 else _rotation(seed)
    info = read_info(_write(tmp_path, synthetic_info(40.0, mount=mount, seed=seed)))
    frame = estimate_frame(info, min_r2=0.5)
    assert frame.forward_method == "speed-fit"
    np.testing.assert_allclose(frame.rotation, mount.T, atol=0.05)
    d = dynamics(info, 8.0, 12.0, frame=frame)
    truth = vehicle_motion(8.0 + (np.arange(40) + 0.5) / 10.0)
    np.testing.assert_allclose(d[:, 0], truth["a_x"], atol=0.25)
    np.testing.assert_allclose(d[:, 1], truth["v"], atol=0.3)
    np.testing.assert_allclose(d[:, 2], truth["a_y"], atol=0.4)
    np.testing.assert_allclose(d[:, 3], truth["yaw_rate"], atol=0.02)


def test_speed_is_interpolated_over_invalid_fixes(tmp_path: Path) -> None:
    data = synthetic_info(12.0, noise=0.0)
    for k in (4, 5, 6):
        data["locations"][k]["speed"] = -1
    info = read_info(_write(tmp_path, data))
    d = dynamics(info, 4.0, 8.0)
    keep = [k for k in range(len(info.location_t_s)) if k not in (4, 5, 6)]
    t, v = info.location_t_s[keep], info.speed_mps[keep]
    expected = np.interp(4.05 + np.arange(40) / 10, t, v)
    assert (np.diff(expected[:30]) < 0).all()  # a straight line from fix 3 to fix 7
    np.testing.assert_allclose(d[:, 1], expected, rtol=1e-5)


def test_too_few_valid_speeds_is_an_error_not_zeros(tmp_path: Path) -> None:
    data = synthetic_info(12.0)
    for loc in data["locations"]:
        loc["speed"] = -1
    info = read_info(_write(tmp_path, data))
    with pytest.raises(BDDFormatError, match=r"'locations\[\]\.speed'.*0 valid speeds"):
        dynamics(info, 0.0, 4.0)


def test_window_beyond_the_imu_is_an_error(tmp_path: Path) -> None:
    info = read_info(_write(tmp_path, synthetic_info(20.0)))
    with pytest.raises(BDDFormatError, match=r"'accelerometer'.*samples cover"):
        dynamics(info, 20.0, 24.0)


@pytest.mark.parametrize(
    ("content", "error", "message"),
    [
        ("", EmptyInfoError, "file is empty"),
        ("{}", EmptyInfoError, "no fields"),
        ("{not json", BDDFormatError, "not valid JSON"),
        ("[]", BDDFormatError, "expected a JSON object"),
        ({"startTime": 5, "endTime": 9}, BDDFormatError, "'locations': missing"),
        ({"startTime": 5, "endTime": 9, "locations": {}}, BDDFormatError, "expected a list"),
        ({"endTime": 9, "locations": []}, BDDFormatError, "'startTime': missing"),
        ({"startTime": 9, "endTime": 5, "locations": []}, BDDFormatError, "not after"),
    ],
)
def test_malformed_info_names_file_and_field(tmp_path: Path, content, error, message) -> None:
    path = _write(tmp_path, content)
    with pytest.raises(error, match=message) as caught:
        read_info(path)
    assert str(path) in str(caught.value)


def test_bad_element_is_named_with_its_index(tmp_path: Path) -> None:
    data = synthetic_info(6.0)
    data["locations"][3]["speed"] = "fast"
    del data["gyro"][7]["z"]
    with pytest.raises(BDDFormatError, match=r"'locations\[3\]\.speed': expected a number"):
        read_info(_write(tmp_path, data))
    data["locations"][3]["speed"] = 1.0
    with pytest.raises(BDDFormatError, match=r"'gyro\[7\]\.z': missing"):
        read_info(_write(tmp_path, data))


def test_missing_imu_reads_but_has_no_dynamics(tmp_path: Path) -> None:
    data = synthetic_info(6.0)
    del data["accelerometer"], data["gyro"]
    info = read_info(_write(tmp_path, data))
    assert info.accel_g.shape == (0, 3)
    with pytest.raises(BDDFormatError, match="'accelerometer': 0 samples"):
        dynamics(info, 0.0, 4.0)


def test_unsorted_duplicate_timestamps_are_sorted_and_dropped(tmp_path: Path) -> None:
    data = synthetic_info(6.0)
    data["locations"] = data["locations"][::-1] + data["locations"][:1]
    info = read_info(_write(tmp_path, data))
    assert np.all(np.diff(info.location_t_s) > 0) and len(info.location_t_s) == 6


def test_find_videos_accepts_both_layouts(tmp_path: Path, bdd_info_dir: Path) -> None:
    (tmp_path / "videos" / "train").mkdir(parents=True)
    (tmp_path / "videos" / "100k" / "val").mkdir(parents=True)
    (tmp_path / "info" / "100k" / "train").mkdir(parents=True)
    (tmp_path / "videos" / "train" / "aaa.mov").write_bytes(b"x")
    (tmp_path / "videos" / "train" / "notes.txt").write_text("x")
    (tmp_path / "videos" / "100k" / "val" / "bbb.mov").write_bytes(b"x")
    shutil.copy(bdd_info_dir / f"{TURNING}.json", tmp_path / "info" / "100k" / "train" / "aaa.json")
    videos = find_videos(tmp_path)
    assert [(v.name, v.split) for v in videos] == [("aaa", "train"), ("bbb", "val")]
    assert videos[0].info_path is not None and videos[1].info_path is None
    assert [v.name for v in find_videos(tmp_path, splits=["val"])] == ["bbb"]
    (tmp_path / "videos" / "100k" / "train").mkdir()
    (tmp_path / "videos" / "100k" / "train" / "aaa.mov").write_bytes(b"x")
    with pytest.raises(BDDFormatError, match="'aaa' also at"):
        find_videos(tmp_path)
    with pytest.raises(BDDFormatError, match="no 'videos' folder"):
        find_videos(tmp_path / "nowhere")


def test_the_other_accelerometer_sign_contradicts_camera_and_course(bdd_info_dir: Path) -> None:
    """Why accel_sign defaults to -1: with +1, forward points into the screen and a right
    turn comes out as a left one."""
    info = read_info(bdd_info_dir / f"{TURNING}.json")
    flipped = estimate_frame(info, accel_sign=1.0)
    assert flipped.forward_method == "speed-fit" and flipped.forward[2] > 0.9  # +z: the screen
    assert dynamics(info, 0.0, 40.0, frame=flipped)[:, 3].sum() / 10.0 > np.radians(60)
