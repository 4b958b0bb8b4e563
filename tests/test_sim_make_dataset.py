"""Tests of envcomplex.sim.make_dataset (and its drive and phone parts) on tiny datasets."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from envcomplex.data import bdd
from envcomplex.data.keyframes import probe_video
from envcomplex.data.labels import read_labels
from envcomplex.data.samples import SampleStore
from envcomplex.jobs import read_skipped
from envcomplex.sim import make_dataset as md
from envcomplex.sim.detectors.oracle import OracleDetector
from envcomplex.sim.drive import drive
from envcomplex.sim.phone import Track
from envcomplex.sim.rubric import TABLE_II_FREQUENCIES, score_to_level

TINY = ["--videos", "3", "--seconds", "8", "--size", "160x90", "--no-progress"]
NAMES = [md.video_name(0, k) for k in range(3)]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "ds"
    assert md.main([*TINY, "--out", str(out)]) == 0
    return out


def _records(out: Path) -> list[dict]:
    return [json.loads((out / "scores" / f"{n}.json").read_text()) for n in NAMES]


def _ref_10hz(track: Track, n: int) -> np.ndarray:
    """The recorder's step dynamics averaged over 0.1 s bins, in ISO signs (left positive)."""
    t = (np.arange(n * 50) + 0.5) / 500
    k = np.clip(np.searchsorted(track.t_s, t, "left") - 1, 0, len(track.dynamics) - 1)
    ref = track.dynamics[k].reshape(n, 50, 4).mean(1)
    ref[:, 2:] *= -1
    return ref


def test_layout_and_field_names(tiny: Path) -> None:
    for name in NAMES:
        video = probe_video(tiny / "videos" / "train" / f"{name}.mov")
        assert (video.fps, video.width, video.height) == (30.0, 160, 90)
        info = json.loads((tiny / "info" / "train" / f"{name}.json").read_text())
        assert set(info) == {
            "startTime",
            "endTime",
            "rideID",
            "filename",
            "timelapse",
            "locations",
            "accelerometer",
            "gyro",
        }
        assert info["timelapse"] is False and info["filename"] == f"{name}.mov"
        duration_s = (info["endTime"] - info["startTime"]) / 1000
        assert video.n_frames == round(duration_s * 30)
        assert set(info["locations"][0]) == {
            "timestamp",
            "latitude",
            "longitude",
            "speed",
            "course",
            "accuracy",
        }
        assert set(info["accelerometer"][0]) == set(info["gyro"][0]) == {"timestamp", "x", "y", "z"}
        assert abs(len(info["locations"]) - duration_s) <= 1.5  # 1 Hz
        imu_dt = np.diff([a["timestamp"] for a in info["accelerometer"]])
        assert abs(np.median(imu_dt) - 20) <= 1  # ~50 Hz
        accel = np.array([[a["x"], a["y"], a["z"]] for a in info["accelerometer"]])
        record = json.loads((tiny / "scores" / f"{name}.json").read_text())
        up_in_phone = np.array(record["phone"]["mount"])[:, 2]
        # gravity included, BDD's sign: about -1 g along the phone's upward axis
        assert accel.mean(0) @ up_in_phone == pytest.approx(-1.0, abs=0.05)
        assert (tiny / "boxes" / f"{name}.json").is_file()
    assert not list((tiny / "videos" / "train").glob(".*"))  # no temporary files left


def test_read_info_accepts_every_info_file(tiny: Path) -> None:
    videos = bdd.find_videos(tiny)
    assert [v.name for v in videos] == NAMES
    for v in videos:
        info = bdd.read_info(v.info_path)
        assert info.duration_s == pytest.approx(8.0)
        assert bdd.estimate_frame(info).gravity_g == pytest.approx(1.0, abs=0.05)


def test_dynamics_recovers_the_simulator(tmp_path: Path) -> None:
    """A 40 s random drive (seed 2: lane changes, speed changes): bdd.dynamics() from the
    info file, with the frame estimated as for BDD, follows what the simulator recorded."""
    out = tmp_path / "ds"
    args = ["--videos", "1", "--seconds", "40", "--size", "64x36", "--seed", "2"]
    assert md.main([*args, "--ego-mix", "random=1", "--out", str(out), "--no-progress"]) == 0
    config = md.DatasetConfig(seconds=40, width=64, height=36, seed=2, ego_mix=(0, 1, 0))
    truth = drive(md.video_plan(config, 0))  # the same drive again (deterministic)
    assert truth.end_reason == "complete"
    info = bdd.read_info(out / "info" / "train" / f"{md.video_name(2, 0)}.json")
    frame = bdd.estimate_frame(info)
    got = bdd.dynamics(info, 0.0, 40.0, 10.0, frame)  # (400, 4)
    ref = _ref_10hz(truth.track, len(got))
    assert ref[:, 0].std() > 1.0 and ref[:, 3].std() > 0.05  # there is something to recover
    speed_rmse = np.sqrt(np.mean((got[:, 1] - ref[:, 1]) ** 2))
    ax_rmse = np.sqrt(np.mean((got[:, 0] - ref[:, 0]) ** 2))
    assert speed_rmse < 0.3  # [m/s] GPS at 1 Hz, noise 0.1 m/s
    assert ax_rmse < 0.5 * ref[:, 0].std()
    turning = np.abs(ref[:, 3]) > 0.05  # [rad/s] lane changes
    assert turning.sum() >= 5
    assert np.mean(np.sign(got[turning, 3]) == np.sign(ref[turning, 3])) > 0.9
    assert np.corrcoef(got[:, 3], ref[:, 3])[0, 1] > 0.8


def test_boxes_match_the_oracle(tiny: Path) -> None:
    config = md.DatasetConfig(seconds=8, width=160, height=90)
    oracle = OracleDetector(160, 90)
    seen: dict[int, object] = {}
    states = (0, 7, 60, 119)

    def on_state(env: object, k: int) -> None:
        if k in states:
            seen[k] = oracle.detect_env(env)

    drive(md.video_plan(config, 0), on_state)
    frames = json.loads((tiny / "boxes" / f"{NAMES[0]}.json").read_text())["frames"]
    assert [f["index"] for f in frames] == list(range(240))
    n_boxes = 0
    for k in states:
        for i in md.frames_of_state(k, 15, 30):
            labels = frames[i]["labels"]
            assert [lab["category"] for lab in labels] == seen[k].categories
            got = np.array([[lab["box2d"][c] for c in ("x1", "y1", "x2", "y2")] for lab in labels])
            np.testing.assert_allclose(got.reshape(-1, 4), seen[k].boxes, atol=0.006)
            n_boxes += len(labels)
    assert n_boxes > 0


def test_labels_pass_the_reader_and_prepare_makes_a_store(tiny: Path, tmp_path: Path) -> None:
    from envcomplex import prepare

    rows = read_labels(tiny / "labels.csv", set(NAMES))
    records = _records(tiny)
    n_segments = sum(len(r["segments"]) for r in records)
    assert len(rows) == n_segments == 6
    rubric = json.loads((tiny / "rubric.json").read_text())
    assert rubric["calibrated"] is False  # 6 segments: the provisional thresholds
    levels = {
        (r["video"], s["start_s"]): score_to_level(s["score"], rubric["thresholds"])
        for r in records
        for s in r["segments"]
    }
    assert all(levels[(row.video, row.start_s)] == row.complexity for row in rows)
    assert all(row.driving == 1 for row in rows)  # these egos never stand still
    store = tmp_path / "store"
    argv = ["--bdd-root", str(tiny), "--labels", str(tiny / "labels.csv"), "--detector", "labels"]
    assert prepare.main([*argv, "--out", str(store), "--no-progress", "--previews", "0"]) == 0
    samples = SampleStore(store)
    assert len(samples) == 6
    assert sorted(set(samples.groups)) == NAMES
    # the heat maps saw the oracle's boxes
    assert sum(sum(samples.meta(i)["n_boxes"]) for i in range(len(samples))) > 0


def test_rerun_skips_finished_videos(tiny: Path, capsys: pytest.CaptureFixture) -> None:
    before = {p: p.stat().st_mtime_ns for p in (tiny / "videos" / "train").iterdir()}
    assert md.main([*TINY, "--out", str(tiny)]) == 0
    assert "0 videos made" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in (tiny / "videos" / "train").iterdir()} == before


def test_changed_settings_are_refused(tiny: Path, capsys: pytest.CaptureFixture) -> None:
    before = {p: p.stat().st_mtime_ns for p in tiny.rglob("*") if p.is_file()}
    assert md.main([*TINY, "--fps", "15", "--out", str(tiny)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"error: {tiny} was made with other settings: fps ")
    assert "(now 15)" in line
    assert {p: p.stat().st_mtime_ns for p in tiny.rglob("*") if p.is_file()} == before


def test_fresh_makes_the_dataset_again(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    argv = ["--videos", "1", "--seconds", "4", "--size", "64x36", "--no-progress"]
    assert md.main([*argv, "--out", str(out)]) == 0
    assert md.main([*argv, "--fps", "10", "--out", str(out)]) == 2
    assert md.main([*argv, "--fps", "10", "--fresh", "--out", str(out)]) == 0
    video = probe_video(out / "videos" / "train" / f"{md.video_name(0, 0)}.mov")
    assert video.fps == 10.0 and json.loads((out / "job.json").read_text())["settings"]["fps"] == 10


def test_a_dataset_without_a_job_record_is_still_checked(tiny: Path) -> None:
    """A dataset made before ``job.json`` is resumed against its ``dataset.json``."""
    record = json.loads((tiny / "job.json").read_text())
    assert record["command"] == "envcomplex.sim.make_dataset" and record["settings"]["fps"]
    (tiny / "job.json").unlink()
    assert md.main([*TINY, "--fps", "15", "--out", str(tiny)]) == 2
    assert not (tiny / "job.json").exists()
    assert md.main([*TINY, "--out", str(tiny)]) == 0
    assert json.loads((tiny / "job.json").read_text()) == record


def test_same_seed_gives_identical_files_with_two_workers(tiny: Path, tmp_path: Path) -> None:
    other = tmp_path / "again"
    assert md.main([*TINY, "--workers", "2", "--out", str(other)]) == 0
    for name in NAMES:
        for sub in ("info/train", "boxes"):
            a = (tiny / sub / f"{name}.json").read_bytes()
            assert a == (other / sub / f"{name}.json").read_bytes(), f"{sub}/{name}"
    assert (tiny / "labels.csv").read_bytes() == (other / "labels.csv").read_bytes()


def test_a_failed_video_is_listed_and_retried(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "ds"
    real = md.make_video
    argv = ["--videos", "2", "--seconds", "4", "--size", "64x36", "--no-progress"]

    def broken(config: md.DatasetConfig, k: int, out: Path, phone=None) -> dict:
        if k == 1:
            raise RuntimeError("renderer exploded")
        return real(config, k, out, phone)

    monkeypatch.setattr(md, "make_video", broken)
    assert md.main([*argv, "--out", str(out)]) == 1  # some item failed
    with open(out / "skipped.csv", newline="") as f:
        failed = list(csv.DictReader(f))
    assert [(r["item"], r["outcome"], r["reason"]) for r in failed] == [
        (md.video_name(0, 1), "failed", "error")
    ]
    assert "renderer exploded" in failed[0]["detail"]
    assert not (out / ".tmp").exists()  # no half-made video left behind
    assert [r.video for r in read_labels(out / "labels.csv")] == [md.video_name(0, 0)]
    monkeypatch.setattr(md, "make_video", real)
    assert md.main([*argv, "--out", str(out)]) == 0
    assert (out / "skipped.csv").read_text().strip() == "item,part,outcome,reason,detail"
    assert {r.video for r in read_labels(out / "labels.csv")} == {
        md.video_name(0, k) for k in (0, 1)
    }


KILL_MID_VIDEO = """
import os, signal, sys
from envcomplex.sim import make_dataset as md
from envcomplex import io
real = io.atomic_write_bytes
def write(path, data):
    if path.name == os.environ["KILL_AT"]:
        real(path, data)
        os.kill(os.getpid(), signal.SIGKILL)  # the process dies between two files of video 1
    return real(path, data)
import envcomplex.parallel as parallel
parallel.atomic_write_bytes = write
md.main(sys.argv[1:])
"""


def test_a_kill_mid_video_resumes_to_the_same_dataset(tiny: Path, tmp_path: Path) -> None:
    """Killed (SIGKILL) while video 1's files are being written, the rerun makes video 1
    again and the dataset equals one made in a single run."""
    import os
    import subprocess
    import sys

    out = tmp_path / "killed"
    argv = [*TINY, "--out", str(out)]
    env = {**os.environ, "KILL_AT": f"{NAMES[1]}.json"}  # its first file: boxes/ (sorted)
    killed = subprocess.run(
        [sys.executable, "-c", KILL_MID_VIDEO, *argv], capture_output=True, env=env
    )
    assert killed.returncode == -9, killed.stderr.decode()[-2000:]
    assert (out / "scores" / f"{NAMES[0]}.json").is_file()
    assert not (out / "scores" / f"{NAMES[1]}.json").exists()  # not done: no score file
    assert md.main(argv) == 0
    for sub in ("info/train", "boxes"):  # as in one run (score files hold timings)
        for name in NAMES:
            a, b = (d / sub / f"{name}.json" for d in (tiny, out))
            assert a.read_bytes() == b.read_bytes(), f"{sub}/{name}"
    assert (out / "labels.csv").read_bytes() == (tiny / "labels.csv").read_bytes()


def test_calibration_on_the_whole_dataset_follows_table_ii(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    records = [
        {
            "video": f"v{k:03d}",
            "end_reason": "complete",
            "segments": [
                {"start_s": 4.0 * j, "end_s": 4.0 * j + 4, "score": float(s), "driving": 1}
                for j, s in enumerate(rng.gamma(2.0, 1.0, 10))
            ],
        }
        for k in range(300)
    ]
    summary = md.write_labels(tmp_path, records)
    assert summary["calibrated"] is True and summary["segments"] == 3000
    np.testing.assert_allclose(summary["frequencies"], TABLE_II_FREQUENCIES, atol=0.002)
    assert (tmp_path / "rubric.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    written = json.loads((tmp_path / "rubric.json").read_text())
    assert written["thresholds"] == summary["thresholds"]
    rows = read_labels(tmp_path / "labels.csv")
    counts = np.bincount([r.complexity for r in rows], minlength=5)
    assert counts.tolist() == summary["counts"]


@pytest.mark.parametrize(("sim_hz", "fps"), [(15, 30), (10, 30), (30, 30), (20, 10), (7, 30)])
def test_every_frame_shows_exactly_one_state(sim_hz: int, fps: int) -> None:
    seen = [i for k in range(3 * sim_hz) for i in md.frames_of_state(k, sim_hz, fps)]
    assert seen == list(range(3 * fps))
    for k in range(3 * sim_hz):
        for i in md.frames_of_state(k, sim_hz, fps):
            assert math.floor(i * sim_hz / fps) == k  # the latest state at the frame's time


def test_another_frame_rate(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    argv = ["--videos", "1", "--seconds", "4", "--size", "64x36", "--fps", "20", "--sim-hz", "10"]
    assert md.main([*argv, "--out", str(out), "--no-progress"]) == 0
    video = probe_video(out / "videos" / "train" / f"{md.video_name(0, 0)}.mov")
    assert (video.fps, video.n_frames) == (20.0, 80)
    frames = json.loads((out / "boxes" / f"{md.video_name(0, 0)}.json").read_text())["frames"]
    assert len(frames) == 80


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="ego_mix"):
        md.DatasetConfig(ego_mix=(0.5, 0.5, 0.5))
    with pytest.raises(ValueError, match="seconds"):
        md.DatasetConfig(seconds=2)
    with pytest.raises(TypeError, match="vehicle_count"):
        md.DatasetConfig.from_dict({"vehicle_count": 3})
    assert md.main(["--videos", "1", "--out", "x", "--envs", "highway-slow-v9"]) == 2
    with pytest.raises(SystemExit):
        md.main(["--videos", "1", "--out", "x", "--size", "big"])
    with pytest.raises(SystemExit):
        md.main(["--videos", "1", "--out", "x", "--ego-mix", "robot=1"])


def test_help_names_every_flag(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as e:
        md.main(["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    for flag in (
        "--videos",
        "--out",
        "--seconds",
        "--fps",
        "--size",
        "--sim-hz",
        "--envs",
        "--ego-mix",
        "--seed",
        "--split",
        "--workers",
        "--no-progress",
    ):
        assert flag in text


def test_a_drive_too_short_is_listed_and_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from envcomplex.sim.drive import DriveError

    drives = []

    def short(*args, **kwargs):
        drives.append(1)
        raise DriveError("the drive ended (crash) at 2.0 s, before one 4 s segment")

    monkeypatch.setattr(md, "drive", short)
    out = tmp_path / "ds"
    argv = ["--videos", "1", "--seconds", "4", "--size", "64x36", "--no-progress"]
    assert md.main([*argv, "--out", str(out)]) == 1  # no video: a non-zero exit
    with open(out / "skipped.csv", newline="") as f:
        assert [(r["outcome"], r["reason"]) for r in csv.DictReader(f)] == [
            ("skipped", "too short")
        ]
    assert not (out / ".tmp").exists()  # the temporary video was removed
    assert not list((out / "videos" / "train").iterdir())
    assert md.main([*argv, "--out", str(out)]) == 1 and len(drives) == 1  # not driven again
    assert len(read_skipped(out / "skipped.csv")) == 1  # and still listed


def test_scores_are_the_rubric_of_the_stored_keyframe_boxes(tiny: Path) -> None:
    """A segment's features are the rubric's measurement of the boxes of exactly the 12
    frames prepare takes (keyframe_indices), and its score features_score of them."""
    from envcomplex.data.keyframes import keyframe_indices
    from envcomplex.sim.rubric import features_score, keyframe_view, window_features

    frames = json.loads((tiny / "boxes" / f"{NAMES[0]}.json").read_text())["frames"]
    segment = _records(tiny)[0]["segments"][1]
    views = []
    for i in keyframe_indices(segment["start_s"], segment["end_s"], 30):
        labels = frames[i]["labels"]
        boxes = np.array([[lab["box2d"][c] for c in ("x1", "y1", "x2", "y2")] for lab in labels])
        views.append(keyframe_view(boxes.reshape(-1, 4), (160, 90)))
    assert segment["features"] == pytest.approx(window_features(views, crashed=False))
    assert segment["score"] == pytest.approx(features_score(segment["features"]))


def test_a_rerun_rescores_stale_score_files_from_the_boxes(tiny: Path, tmp_path: Path) -> None:
    """Score files written by an older rubric (other features, another score) are rescored
    from the stored boxes by the next run, which drives nothing again."""
    out = tmp_path / "ds"
    shutil.copytree(tiny, out)
    labels = (out / "labels.csv").read_text()
    path = out / "scores" / f"{NAMES[1]}.json"
    fresh = json.loads(path.read_text())
    stale = {**fresh, "segments": [dict(s) for s in fresh["segments"]]}
    for s in stale["segments"]:
        s["score"], s["features"] = 123.0, {"n_in_view": 4.0, "crashed": 0.0}
    path.write_text(json.dumps(stale))
    (out / "labels.csv").write_text("video,start_s,end_s,complexity,driving\n")
    assert md.main([*TINY, "--out", str(out)]) == 0
    assert json.loads(path.read_text())["segments"] == fresh["segments"]
    assert (out / "labels.csv").read_text() == labels
    (out / "boxes" / f"{NAMES[1]}.json").unlink()
    with pytest.raises(ValueError, match="boxes.*missing"):
        md.rescore(out, stale, md.DatasetConfig(seconds=8, width=160, height=90))


def test_a_segment_beyond_the_stored_boxes_is_refused() -> None:
    from envcomplex.detection.base import Detection
    from envcomplex.sim.drive import Segment

    def frames(n: int) -> dict[int, Detection]:
        return {i: Detection.empty() for i in range(n)}

    with pytest.raises(ValueError, match="needs frame 115, but only 10 frames"):
        md.score_segments([Segment(0.0, 4.0, 1, False)], frames(10), 30, (160, 90))
    (scored,) = md.score_segments([Segment(0.0, 4.0, 1, False)], frames(120), 30, (160, 90))
    assert scored["score"] == 0.0 and scored["features"]["traffic"] == 0.0
