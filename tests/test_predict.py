"""Tests of envcomplex.predict on real dashcam clips, and on the ways real files differ.

The real clips are the two Udacity freeway clips of ``../shared/data/real-dashcam`` (960x540
and 1280x720, 25 fps, H.264 with an AAC track); the variants (``.mov``, 29.97 and 30 fps,
rotation metadata, a truncated file, 640x360, a 2.5 s clip) are made from them with the
ffmpeg binary of the ``imageio-ffmpeg`` wheel.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from envcomplex.data.keyframes import VideoError
from envcomplex.detection import NoneDetector, make_detector
from envcomplex.predict import (
    SIMULATOR_WARNING,
    Classifier,
    PredictConfig,
    fallback_dynamics,
    main,
    predict_video,
    segment_windows,
)

WHITE = "udacity-solidWhiteRight.mp4"  # 960x540, 221 frames
PROJECT = "udacity-project-video-8s.mp4"  # 1280x720, 200 frames


@pytest.fixture(scope="module")
def classifier() -> Classifier:
    return Classifier.load("complexity-sim")


def test_segment_windows() -> None:
    assert segment_windows(8.84) == [(0.0, 4.0), (4.0, 8.0)]
    assert segment_windows(8.84, stride_s=2.0) == [(0.0, 4.0), (2.0, 6.0), (4.0, 8.0)]
    assert segment_windows(4.0) == [(0.0, 4.0)]
    assert segment_windows(2.5) == [(0.0, 2.5)]  # a short clip: one partial segment
    assert segment_windows(0.0) == []


def test_config_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="stride_s must be a positive"):
        PredictConfig(stride_s=0)
    with pytest.raises(ValueError, match="speed_mps must lie"):
        PredictConfig(speed_mps=-1.0)


def test_fallback_is_the_training_mean(classifier: Classifier) -> None:
    mean = classifier.model.dynamics.normalize.mean.numpy()
    dyn = fallback_dynamics(classifier.model)
    assert dyn.shape == (40, 4)
    np.testing.assert_allclose(dyn, np.broadcast_to(mean, (40, 4)))
    assert 5 < mean[1] < 40  # a highway speed [m/s]
    fixed = fallback_dynamics(classifier.model, speed_mps=12.5)
    assert (fixed[:, 1] == 12.5).all() and np.allclose(fixed[:, [0, 2, 3]], mean[[0, 2, 3]])


def test_numpy_probabilities_are_the_networks(classifier: Classifier) -> None:
    rng = np.random.default_rng(0)
    heat = rng.gamma(1.0, 2.0, (12, 72, 128)).astype(np.float32)
    dyn = fallback_dynamics(classifier.model) + rng.normal(0, 0.5, (40, 4)).astype(np.float32)
    np.testing.assert_allclose(
        classifier.probabilities(heat, dyn), classifier.model.predict(heat, dyn), atol=1e-5
    )


def test_shipped_classifier_says_it_is_from_the_simulator(classifier: Classifier) -> None:
    assert classifier.simulator and classifier.trained_on == "simulator"


# ---------------------------------------------------------------------------------------
# End to end with the real YOLOv3-tiny


@pytest.fixture(scope="module")
def predicted(tmp_path_factory, real_dashcam_dir: Path, yolov3_tiny_dir: Path):
    out = tmp_path_factory.mktemp("predict")
    argv = [
        str(real_dashcam_dir / WHITE),
        str(real_dashcam_dir / PROJECT),
        "--out",
        str(out),
        "--detector-arg",
        f"model_dir={yolov3_tiny_dir}",
        "--no-progress",
    ]
    import contextlib
    import io

    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(argv)
    return out, code, stdout.getvalue(), argv


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_command_names_detector_and_classifier_first(predicted) -> None:
    _, code, stdout, _ = predicted
    assert code == 0
    lines = stdout.splitlines()
    assert lines[0].startswith("detector: yolov3-tiny (Darknet, COCO")
    assert lines[1] == "classifier: complexity-sim (trained on: simulator)"
    assert lines[2] == f"note: {SIMULATOR_WARNING}"
    assert lines[3].startswith("reach: ")


@pytest.mark.parametrize(
    ("name", "frames", "size", "boxes"),
    [
        (WHITE, 221, (960, 540), (10, 10)),  # cars ahead from the start
        (PROJECT, 200, (1280, 720), (0, 8)),  # an empty freeway, then a car comes alongside
    ],
)
def test_outputs_exist_and_agree(predicted, name: str, frames: int, size, boxes) -> None:
    out, *_ = predicted
    folder = out / Path(name).stem
    rows = _rows(folder / "segments.csv")
    summary = json.loads((folder / "summary.json").read_text())
    assert [(r["start_s"], r["end_s"]) for r in rows] == [("0", "4"), ("4", "8")]
    assert summary["segments"] == 2 and summary["frames_decoded"] >= 195
    assert (
        summary["detector"].startswith("yolov3-tiny") and summary["classifier"] == "complexity-sim"
    )
    assert summary["warning"] == SIMULATOR_WARNING and summary["image_size"] == list(size)
    for r in rows:
        p = np.array([float(r[f"p{k}"]) for k in range(5)])
        assert abs(p.sum() - 1) < 1e-5 and int(r["level"]) == int(p.argmax())
        assert abs(float(r["expected_level"]) - p @ np.arange(5)) < 1e-5
        per_class = sum(int(v) for k, v in r.items() if k.startswith("boxes_"))
        assert int(r["boxes"]) == per_class
        assert r["dynamics"] == "fallback" and r["partial"] == "0"
    stats = summary["stats"]
    assert stats["levels"] == [sum(int(r["level"]) == k for r in rows) for k in range(5)]
    assert sum(int(r["boxes"]) for r in rows) == sum(stats["classes"].values())
    # what a person sees in the clips: cars, and when they are there
    assert stats["keyframes"] == 24
    assert set(stats["classes"]) <= {"car", "truck"} and stats["classes"]["car"] >= 10
    first, second = (int(r["boxes"]) for r in rows)
    assert first >= boxes[0] and second >= boxes[1]
    if boxes[0] == 0:
        assert first <= 2 and rows[0]["level"] == "0"  # nothing near: the lowest level
    cap = cv2.VideoCapture(str(folder / "annotated.mp4"))
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    width, height = cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT)
    cap.release()
    assert abs(n - frames) <= 1 and width == 960 and height == 960 * size[1] / size[0] + 28
    assert (folder / "timeline.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_rerun_gives_the_same_numbers(
    predicted, real_dashcam_dir, yolov3_tiny_dir, classifier
) -> None:
    out, _, _, argv = predicted
    rows = _rows(out / Path(WHITE).stem / "segments.csv")
    detector = make_detector("yolov3-tiny", model_dir=str(yolov3_tiny_dir))
    again = predict_video(real_dashcam_dir / WHITE, detector, classifier, prefetch=False)
    for r, s in zip(rows, again.segments, strict=True):
        assert [float(r[f"p{k}"]) for k in range(5)] == [float(f"{p:.6f}") for p in s.probs]
        assert int(r["boxes"]) == sum(s.boxes.values())
    assert main(argv) == 0  # a rerun of the command finds both done
    index = json.loads((out / "predict.json").read_text())
    assert {v["status"] for v in index["videos"].values()} == {"done earlier"}


# ---------------------------------------------------------------------------------------
# What real files do


@pytest.mark.parametrize(
    ("name", "fps", "size", "windows", "partial"),
    [
        ("clip", 25.0, (960, 540), [(0, 4)], False),  # .mov with an audio track
        ("ntsc", 30000 / 1001, (640, 360), [(0, 4)], False),  # 29.97 fps
        ("thirty", 30.0, (640, 360), [(0, 4), (4, 8)], False),
        ("rotated", 25.0, (540, 960), [(0, 4)], False),  # rotation metadata: frames upright
        ("short", 25.0, (960, 540), [(0, 2.5)], True),  # shorter than a segment
    ],
)
def test_real_file_variants(video_variants, classifier, name, fps, size, windows, partial) -> None:
    result = predict_video(video_variants[name], NoneDetector(), classifier)
    assert result.fps == pytest.approx(fps, rel=1e-4)
    assert result.image_size == size
    got = [t for s in result.segments for t in (s.start_s, s.end_s)]
    assert got == pytest.approx([t for w in windows for t in w], abs=0.05)
    assert all(s.partial == partial for s in result.segments) and not result.skipped
    assert all(len(s.frame_indices) == 12 for s in result.segments)


def test_header_longer_than_what_decodes(video_variants, classifier) -> None:
    result = predict_video(video_variants["truncated"], NoneDetector(), classifier)
    assert result.header_frames >= 199  # what the header promises
    assert result.frames_decoded < 190
    assert [(s.start_s, s.end_s) for s in result.segments] == [(0.0, 4.0)]
    assert len(result.skipped) == 1 and "the video ends at" in result.skipped[0]["reason"]
    assert result.duration_s == pytest.approx(result.frames_decoded / 25.0)


def test_bad_file_is_named_and_others_go_on(video_variants, tmp_path, capsys) -> None:
    code = main([str(video_variants["broken"]), str(video_variants["short"]), "--out", str(tmp_path),
                 "--detector", "none", "--no-video", "--no-progress"])  # fmt: skip
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "broken.mp4" in err[0]
    index = json.loads((tmp_path / "predict.json").read_text())
    assert index["videos"]["broken"]["status"] == "failed"
    assert "broken.mp4" in index["videos"]["broken"]["reason"]
    assert index["videos"]["short"]["status"] == "done"
    assert (tmp_path / "short" / "segments.csv").is_file()
    (row,) = _rows(tmp_path / "skipped.csv")
    assert (row["item"], row["outcome"], row["reason"]) == ("broken", "failed", "error")
    assert "broken.mp4" in row["detail"]
    with pytest.raises(VideoError, match="broken.mp4"):
        predict_video(video_variants["broken"], NoneDetector(), Classifier.load("complexity-sim"))


def test_info_file_gives_the_dynamics(real_dashcam_dir, bdd_info_dir, classifier) -> None:
    info = sorted(bdd_info_dir.glob("*.json"))[1]  # a 40 s drive
    result = predict_video(real_dashcam_dir / WHITE, NoneDetector(), classifier, dynamics=info)
    assert [s.dynamics_source for s in result.segments] == ["info", "info"]
    assert result.dynamics == f"info {info}"
    plain = predict_video(real_dashcam_dir / WHITE, NoneDetector(), classifier)
    assert [s.dynamics_source for s in plain.segments] == ["fallback", "fallback"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--detector", "none", "--classifier", "no-such-classifier"], "no-such-classifier"),
        (["--stride-s", "0"], "stride_s must be a positive"),
        (["--detector", "nope"], "unknown detector 'nope'"),
        (["--info", "missing.json"], "--info is for one video"),
    ],
)
def test_bad_arguments_are_one_error_line(video_variants, tmp_path, capsys, extra, message) -> None:
    argv = [
        str(video_variants["short"]),
        str(video_variants["clip"]),
        "--out",
        str(tmp_path),
        *extra,
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]


class _Counting(NoneDetector):
    """Detects nothing, and counts the frames it was given."""

    needs_pixels = True

    def __init__(self) -> None:
        self.frames = 0

    def detect(self, frames):
        self.frames += len(frames)
        return super().detect(frames)


def test_overlapping_segments_detect_each_keyframe_once(real_dashcam_dir, classifier) -> None:
    detector = _Counting()
    config = PredictConfig(stride_s=2.0)
    result = predict_video(real_dashcam_dir / WHITE, detector, classifier, config=config)
    assert [(s.start_s, s.end_s) for s in result.segments] == [(0, 4), (2, 6), (4, 8)]
    shared = set(result.segments[0].frame_indices) & set(result.segments[1].frame_indices)
    assert len(shared) == 6  # half a window apart: keyframes 6..11 of one are 0..5 of the next
    assert detector.frames == len(result.keyframes) == 24


def test_no_prefetch_gives_the_same_result(real_dashcam_dir, classifier) -> None:
    a = predict_video(real_dashcam_dir / PROJECT, NoneDetector(), classifier, prefetch=True)
    b = predict_video(real_dashcam_dir / PROJECT, NoneDetector(), classifier, prefetch=False)
    assert [s.probs.tolist() for s in a.segments] == [s.probs.tolist() for s in b.segments]
    assert a.frames_decoded == b.frames_decoded and a.seconds["decode"] > 0


def test_a_dynamics_csv_beside_the_video_is_used(real_dashcam_dir, tmp_path, classifier) -> None:
    import shutil

    video = tmp_path / "drive.mp4"
    shutil.copy(real_dashcam_dir / WHITE, video)
    lines = ["t_s,speed_kmh,a_x_mps2,a_y_mps2,yaw_rate_radps"]
    lines += [f"{t:.2f},54,0.2,0,0" for t in np.arange(0, 9, 0.1)]
    (tmp_path / "drive.dynamics.csv").write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    argv = [str(video), "--out", str(out), "--detector", "none", "--no-video", "--no-progress"]
    assert main(argv) == 0
    rows = _rows(out / "drive" / "segments.csv")
    assert [r["dynamics"] for r in rows] == ["csv", "csv"]
    summary = json.loads((out / "drive" / "summary.json").read_text())
    assert summary["dynamics"] == f"csv {tmp_path / 'drive.dynamics.csv'}"
    result = predict_video(
        video, NoneDetector(), classifier, dynamics=tmp_path / "drive.dynamics.csv"
    )
    dyn = fallback_dynamics(classifier.model, 15.0)
    dyn[:, 0] = 0.2
    dyn[:, [2, 3]] = 0.0
    heat = np.zeros((12, 72, 128), np.float32)
    np.testing.assert_allclose(
        result.segments[0].probs, classifier.probabilities(heat, dyn), atol=1e-6
    )


def test_a_rerun_with_other_settings_is_refused_unless_fresh(video_variants, tmp_path, capsys):
    base = [str(video_variants["short"]), "--out", str(tmp_path), "--detector", "none",
            "--no-video", "--no-progress"]  # fmt: skip
    assert main(base) == 0
    capsys.readouterr()
    assert main([*base, "--stride-s", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {tmp_path} was made with other settings")
    assert "stride_s 4.0 (now 2.0)" in err[0] and "--fresh" in err[0]
    assert main([*base, "--speed-kmh", "50"]) == 2
    assert "speed_mps null (now 13.8" in capsys.readouterr().err
    assert main([*base, "--stride-s", "2", "--fresh"]) == 0
    index = json.loads((tmp_path / "predict.json").read_text())
    assert index["settings"]["stride_s"] == 2.0 and index["videos"]["short"]["status"] == "done"
    assert main([*base, "--stride-s", "2"]) == 0  # the same settings resume
    fresh_out = [*base[:2], str(tmp_path / "new"), *base[3:]]
    assert main([*fresh_out, "--fresh"]) == 0  # --fresh on a new --out: nothing to delete
    index = json.loads((tmp_path / "predict.json").read_text())
    assert index["videos"]["short"]["status"] == "done earlier"


KILL_IN_SECOND_VIDEO = """
import os, signal, sys
import envcomplex.predict as predict
real = predict.write_annotated_video
def write(prediction, path, *args, **kwargs):
    if path.parent.name == os.environ["KILL_AT"]:
        os.kill(os.getpid(), signal.SIGKILL)  # the process dies inside the second video
    return real(prediction, path, *args, **kwargs)
predict.write_annotated_video = write
predict.main(sys.argv[1:])
"""


def test_a_kill_mid_video_resumes_with_the_videos_done(video_variants, tmp_path) -> None:
    """Killed (SIGKILL) inside the second video, after its segments.csv and before its
    summary.json: the rerun keeps the first, predicts the second again, and lists both."""
    import os
    import subprocess
    import sys

    videos = [str(video_variants["short"]), str(video_variants["clip"])]
    argv = [*videos, "--out", str(tmp_path), "--detector", "none", "--no-progress"]
    env = {**os.environ, "KILL_AT": "clip"}
    killed = subprocess.run([sys.executable, "-c", KILL_IN_SECOND_VIDEO, *argv], env=env)
    assert killed.returncode == -9
    assert (tmp_path / "short" / "summary.json").is_file()
    assert (tmp_path / "clip" / "segments.csv").is_file()
    assert not (tmp_path / "clip" / "summary.json").exists()  # not done
    assert main(argv) == 0
    index = json.loads((tmp_path / "predict.json").read_text())
    assert {n: v["status"] for n, v in index["videos"].items()} == {
        "short": "done earlier",
        "clip": "done",
    }
    assert (tmp_path / "clip" / "annotated.mp4").stat().st_size > 0
    assert _rows(tmp_path / "skipped.csv") == []


def test_the_shipped_classifier_flags_real_segments_out_of_its_reach(predicted) -> None:
    """The simulator-trained weights carry their training segments' reach: on the real
    clips, YOLOv3-tiny's overlapping boxes of near cars heap more heat than any simulated
    keyframe held, and the segments where that happens are flagged in every output."""
    from envcomplex.reach import TESTS

    out, *_ = predicted
    flagged = 0
    for name in (WHITE, PROJECT):
        folder = out / Path(name).stem
        rows = _rows(folder / "segments.csv")
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["reach_checked"]
        assert summary["out_of_reach"] == sum(r["out_of_reach"] == "1" for r in rows)
        for r in rows:
            reasons = r["reach"].split("; ") if r["reach"] else []
            assert (r["out_of_reach"] == "1") == bool(reasons)
            assert all(any(x.startswith(t) for t in TESTS) for x in reasons)
        flagged += summary["out_of_reach"]
        k = next((i for i, r in enumerate(rows) if r["out_of_reach"] == "1"), None)
        if k is not None:  # the banner under the level, on that segment's frames
            cap = cv2.VideoCapture(str(folder / "annotated.mp4"))
            cap.set(cv2.CAP_PROP_POS_FRAMES, int(25 * (float(rows[k]["start_s"]) + 2)))
            ok, frame = cap.read()
            cap.release()
            assert ok and np.abs(frame[30:44, 600:900].astype(int) - 60).mean() < 12
    assert flagged >= 1
