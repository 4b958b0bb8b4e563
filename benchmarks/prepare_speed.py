"""Prepare speed: seconds per 40 s 1280x720 video with the real YOLOv3-tiny, against predict.

A plain folder of ``--videos`` real 40 s 1280x720 dashcam videos (the 8 s Udacity clip of
``../shared/data/real-dashcam`` played ``--duration-s / 8`` times over, H.264 when the
``imageio-ffmpeg`` wheel is there to copy it, else re-encoded as MPEG-4 by OpenCV), every
4 s segment labelled, no dynamics. ``python -m envcomplex.prepare --videos DIR --detector
yolov3-tiny`` (one worker) and :func:`envcomplex.predict.predict_video` (the pipeline of
``python -m envcomplex.predict``) run on the same videos with the same detector, in
alternating rounds, so that the ratio of the two is measured on the same machine state; the
machine's speed varies 2x from day to day, so the ratio is the figure that holds. Target:
prepare no slower than predict (ratio <= 1). Then prepare again with ``--workers 2``: what
800 videos take on 2 cores (target: under 2.5 h).

    python -m benchmarks.prepare_speed --json docs/results/prepare_speed.json

The detector's files come from the cache that ``python -m envcomplex.detection.fetch
yolov3-tiny`` fills, else ``../shared/data/yolov3-tiny`` (``--model-dir`` to name them).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import cv2

from benchmarks._common import finish, parser
from benchmarks.predict_speed import DEFAULT_VIDEO, _model_dir
from envcomplex.cli import UsageError, at_least, positive, run
from envcomplex.data.keyframes import probe_video
from envcomplex.data.labels import segment_windows
from envcomplex.detection import make_detector
from envcomplex.predict import Classifier, predict_video
from envcomplex.prepare import main as prepare_main

TARGET_RATIO = 1.0  # prepare's seconds per video over predict's
TARGET_HOURS_800 = 2.5  # 800 videos with 2 workers [h]


def long_video(clip: Path, out: Path, duration_s: float) -> str:
    """``clip`` played over until ``duration_s``, written to ``out``; returns how."""
    try:
        import imageio_ffmpeg

        loops = max(int(round(duration_s / 8.0)) - 1, 0)
        command = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-y",
                   "-stream_loop", str(loops), "-i", str(clip), "-t", f"{duration_s:g}",
                   "-an", "-c:v", "copy", str(out)]  # fmt: skip
        subprocess.run(command, check=True)
        return "H.264, copied"
    except ImportError:
        pass
    cap = cv2.VideoCapture(str(clip))
    fps = cap.get(cv2.CAP_PROP_FPS)
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for k in range(int(round(duration_s * fps))):
        writer.write(frames[k % len(frames)])
    writer.release()
    return "MPEG-4 Part 2, re-encoded by OpenCV"


def _folder(root: Path, clip: Path, n_videos: int, duration_s: float) -> tuple[Path, str, int]:
    """The plain folder of videos and its labels file; returns (labels, codec, segments)."""
    videos = root / "videos"
    videos.mkdir(parents=True)
    first = videos / "drive-00.mp4"
    codec = long_video(clip, first, duration_s)
    for k in range(1, n_videos):
        os.link(first, videos / f"drive-{k:02d}.mp4")
    windows = segment_windows(probe_video(first).duration_s)
    lines = ["video,start_s,end_s,complexity,driving"]
    lines += [f"drive-{k:02d},{a:g},{b:g},{k % 5},1" for k in range(n_videos) for a, b in windows]
    labels = root / "labels.csv"
    labels.write_text("\n".join(lines) + "\n")
    return labels, codec, len(windows)


def _prepare(root: Path, labels: Path, out: Path, model_dir: str | None, workers: int) -> dict:
    argv = ["--videos", str(root / "videos"), "--labels", str(labels), "--out", str(out),
            "--detector", "yolov3-tiny", "--workers", str(workers), "--previews", "0",
            "--no-progress"]  # fmt: skip
    if model_dir is not None:
        argv += ["--detector-arg", f"model_dir={model_dir}"]
    with contextlib.redirect_stdout(io.StringIO()):
        start = time.perf_counter()
        code = prepare_main(argv)
        wall = time.perf_counter() - start
    if code != 0:
        raise RuntimeError(f"prepare failed with status {code}")
    return {"wall": wall, **json.loads((out / "prepare.json").read_text())}


def main_benchmark(argv: list[str] | None = None) -> dict:
    """The figures of the module docstring; bad input raises a UsageError."""
    p = parser("python -m benchmarks.prepare_speed", __doc__.splitlines()[0])
    p.add_argument("--clip", type=Path, default=DEFAULT_VIDEO, help="the real 1280x720 clip")
    p.add_argument("--model-dir", type=Path, default=None, help="YOLOv3-tiny's files")
    p.add_argument("--duration-s", type=positive, default=40.0, help="each video's length [s]")
    p.add_argument("--videos", type=at_least(1), default=2, help="videos in the folder")
    p.add_argument("--repeat", type=at_least(1), default=3, help="rounds of each (the median)")
    args = p.parse_args(argv)
    if not args.clip.is_file():
        raise UsageError(f"--clip {args.clip}: no such file")
    model_dir = _model_dir(args.model_dir)
    try:
        detector = make_detector("yolov3-tiny", model_dir=model_dir)
    except (ValueError, FileNotFoundError) as e:
        raise UsageError(str(e)) from None
    classifier = Classifier.load("complexity-sim")

    with tempfile.TemporaryDirectory(prefix="prepare-speed-") as tmp:
        root = Path(tmp)
        labels, codec, segments = _folder(root, args.clip, args.videos, args.duration_s)
        videos = sorted((root / "videos").iterdir())
        predict_video(videos[0], detector, classifier)  # warm-up: OpenCV's DNN set-up, caches
        prepared, predicted = [], []
        for k in range(args.repeat):  # alternating, so that both see the same machine
            prepared.append(_prepare(root, labels, root / f"store-{k}", model_dir, 1))
            start = time.perf_counter()
            for video in videos:
                predict_video(video, detector, classifier)
            predicted.append(time.perf_counter() - start)
        two = _prepare(root, labels, root / "store-2-workers", model_dir, 2)

    n = args.videos
    prepare_s = statistics.median(r["wall"] for r in prepared) / n
    predict_s = statistics.median(predicted) / n
    two_s = two["wall"] / n
    stages = {k: v / n for k, v in prepared[-1]["seconds"].items() if k != "wall"}
    figures = {
        "video": f"{args.clip.name} played to {args.duration_s:g} s, 1280x720, {codec}",
        "videos": n,
        "segments_per_video": segments,
        "detector": detector.description,
        "rounds": args.repeat,
        "prepare_seconds_per_video": prepare_s,
        "prepare_seconds_per_video_rounds": [r["wall"] / n for r in prepared],
        "predict_seconds_per_video": predict_s,
        "predict_seconds_per_video_rounds": [w / n for w in predicted],
        "prepare_over_predict": prepare_s / predict_s,
        "target_prepare_over_predict": TARGET_RATIO,
        **{f"prepare_{k}_seconds_per_video": v for k, v in stages.items()},
        "prepare_seconds_per_video_2_workers": two_s,
        "hours_for_800_videos_2_workers": 800 * two_s / 3600,
        "target_hours_for_800_videos": TARGET_HOURS_800,
        "samples_per_video": two["samples_in_store"] / n,
    }
    figures["target_met"] = bool(
        figures["prepare_over_predict"] <= TARGET_RATIO
        and figures["hours_for_800_videos_2_workers"] < TARGET_HOURS_800
    )
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    raise SystemExit(run(main_benchmark))
