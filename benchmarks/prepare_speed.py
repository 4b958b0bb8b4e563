"""Prepare speed: seconds per 40 s 1280x720 video with the real YOLOv3-tiny, against predict.

A plain folder of ``--videos`` real 40 s 1280x720 dashcam videos (the 8 s Udacity clip of
``../shared/data/real-dashcam`` played ``--duration-s / 8`` times over, H.264 when the
``imageio-ffmpeg`` wheel is there to copy it, else re-encoded as MPEG-4 by OpenCV), every
4 s segment labelled, no dynamics. In alternating rounds, on the same videos with the same
detector, so that their ratio is measured on the same machine state: ``prepare``'s work on
each video (:func:`envcomplex.prepare.process_video` and the shard written) and
``predict``'s (:func:`envcomplex.predict.predict_video`). The machine's speed varies 2x
from day to day, so the ratio is the figure that holds; target: prepare no slower than
predict (ratio <= 1). Then the command itself, ``python -m envcomplex.prepare --videos DIR
--detector yolov3-tiny``, with 1 and with 2 workers (start-up included): what 800 videos
take on 2 cores with the faster (target: under 2.5 h).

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
from envcomplex.data.labels import read_labels, segment_windows
from envcomplex.data.samples import SampleWriter
from envcomplex.data.sources import find_sources
from envcomplex.detection import make_detector
from envcomplex.predict import Classifier, predict_video
from envcomplex.prepare import PrepareSettings, process_video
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
        sources = find_sources(videos=root / "videos")
        rows = read_labels(labels)
        settings = PrepareSettings("yolov3-tiny")
        predict_video(sources[0].video_path, detector, classifier)  # warm-up: DNN set-up, caches
        prepared, predicted, stages = [], [], []
        for k in range(args.repeat):  # alternating, so that both see the same machine
            writer = SampleWriter(root / f"store-{k}", settings.spec)
            start = time.perf_counter()
            for source in sources:
                result = process_video(source, [r for r in rows if r.video == source.name],
                                       settings, detector)  # fmt: skip
                writer.write_shard(source.name, result.samples)
                stages.append(result.seconds)
            prepared.append(time.perf_counter() - start)
            start = time.perf_counter()
            for source in sources:
                predict_video(source.video_path, detector, classifier)
            predicted.append(time.perf_counter() - start)
        one = _prepare(root, labels, root / "store-1-worker", model_dir, 1)
        two = _prepare(root, labels, root / "store-2-workers", model_dir, 2)

    n = args.videos
    ratios = [a / b for a, b in zip(prepared, predicted)]
    command_s = {w: r["wall"] / n for w, r in ((1, one), (2, two))}
    best = min(command_s, key=command_s.get)
    stage = {k: statistics.median(s[k] for s in stages) for k in stages[0]}
    figures = {
        "video": f"{args.clip.name} played to {args.duration_s:g} s, 1280x720, {codec}",
        "videos": n,
        "segments_per_video": segments,
        "detector": detector.description,
        "rounds": args.repeat,
        "prepare_seconds_per_video": statistics.median(prepared) / n,
        "prepare_seconds_per_video_rounds": [w / n for w in prepared],
        "predict_seconds_per_video": statistics.median(predicted) / n,
        "predict_seconds_per_video_rounds": [w / n for w in predicted],
        "prepare_over_predict": statistics.median(ratios),
        "prepare_over_predict_rounds": ratios,
        "target_prepare_over_predict": TARGET_RATIO,
        **{f"prepare_{k}_seconds_per_video": v for k, v in stage.items()},
        "command_seconds_per_video_1_worker": command_s[1],
        "command_seconds_per_video_2_workers": command_s[2],
        "workers_for_800": best,
        "hours_for_800_videos": 800 * command_s[best] / 3600,
        "target_hours_for_800_videos": TARGET_HOURS_800,
        "samples_per_video": two["samples_in_store"] / n,
    }
    figures["target_met"] = bool(
        figures["prepare_over_predict"] <= TARGET_RATIO
        and figures["hours_for_800_videos"] < TARGET_HOURS_800
    )
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    raise SystemExit(run(main_benchmark))
