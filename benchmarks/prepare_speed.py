"""Prepare speed: seconds per 40 s BDD100K-sized video, stage by stage.

Writes a 1280x720, 30 fps, 40 s ``mp4v`` video and a GPS/IMU info file in a temporary
BDD100K tree, then times :func:`envcomplex.prepare.process_video` on its ten labelled
segments: keyframes (one decoding pass, 120 keyframes converted to images), heat maps
(20 boxes per keyframe from a stand-in detector that needs pixels but costs nothing) and
dynamics, and again with the ``darknet`` backend on the tiny test network. The baseline is
decoding every frame to an image (``cap.read()``), as a naive reader would. The 2-core
figure is the wall time of ``python -m envcomplex.prepare --workers 2`` over four videos;
``process_video_cpu_s`` is the CPU time of one video (all threads), which other jobs on a
shared machine disturb less than wall times.

    python -m benchmarks.prepare_speed --json runs/prepare_speed.json
"""

from __future__ import annotations

import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from benchmarks._common import finish, parser
from envcomplex.cli import at_least, positive
from envcomplex.data.bdd import find_videos
from envcomplex.data.labels import read_labels, segment_windows
from envcomplex.data.synthetic import synthetic_info, write_tiny_darknet, write_video
from envcomplex.detection import Detection
from envcomplex.detection.darknet import DarknetDetector
from envcomplex.prepare import PrepareSettings, main, process_video

CLASSES = ("car", "person", "traffic light", "truck")


class FixedBoxes:
    """A stand-in detector: needs pixels, returns the same 20 boxes for every frame."""

    needs_pixels = True

    def __init__(self, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        x1, y1 = rng.uniform(0, 1100, 20), rng.uniform(0, 600, 20)
        boxes = np.stack([x1, y1, x1 + rng.uniform(10, 180, 20), y1 + rng.uniform(10, 120, 20)], 1)
        self.detection = Detection(boxes, [CLASSES[i % 4] for i in range(20)])

    def detect(self, frames):
        return [self.detection for _ in frames]


def _tree(root: Path, n_videos: int, duration_s: float, seed: int) -> None:
    video = write_video(root / "videos" / "train" / "v0.mov", duration_s, 30.0, (1280, 720), seed)
    info = root / "info" / "train" / "v0.json"
    info.parent.mkdir(parents=True)
    info.write_text(json.dumps(synthetic_info(duration_s, seed=seed)))
    lines = ["video,start_s,end_s,complexity,driving"]
    for k in range(n_videos):
        if k:
            os.link(video, video.with_name(f"v{k}.mov"))
            os.link(info, info.with_name(f"v{k}.json"))
        lines += [f"v{k},{a:g},{b:g},1,1" for a, b in segment_windows(duration_s)]
    (root / "labels.csv").write_text("\n".join(lines) + "\n")


def _read_every_frame(path: Path) -> float:
    start = time.perf_counter()
    cap = cv2.VideoCapture(str(path))
    while cap.read()[0]:
        pass
    cap.release()
    return time.perf_counter() - start


def _timed(video, rows, settings, detector, repeat: int) -> dict[str, float]:
    runs = []
    for _ in range(repeat):
        start, cpu = time.perf_counter(), time.process_time()
        result = process_video(video, rows, settings, detector)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        if len(result.samples) != len(rows):
            raise RuntimeError(f"benchmark video lost segments: {result.skipped}")
        runs.append({**result.seconds, "wall": wall, "cpu": cpu})
    return {k: statistics.median(r[k] for r in runs) for k in runs[0]}


def main_benchmark(argv: list[str] | None = None) -> dict:
    p = parser("python -m benchmarks.prepare_speed", __doc__.splitlines()[0])
    p.add_argument("--repeat", type=at_least(1), default=3, help="timed runs per figure (median)")
    p.add_argument("--duration-s", type=positive, default=40.0, help="video length [s]")
    p.add_argument("--videos", type=at_least(1), default=4, help="videos for the 2-worker figure")
    p.add_argument("--seed", type=int, default=0, help="seed of the synthetic video")
    args = p.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="prepare-speed-") as tmp:
        root = Path(tmp) / "bdd"
        _tree(root, args.videos, args.duration_s, args.seed)
        video = find_videos(root)[0]
        rows = [r for r in read_labels(root / "labels.csv") if r.video == video.name]
        settings = PrepareSettings()
        stages = _timed(video, rows, settings, FixedBoxes(args.seed), args.repeat)
        baseline = statistics.median(
            _read_every_frame(video.video_path) for _ in range(args.repeat)
        )

        net = write_tiny_darknet(Path(tmp) / "net", seed=2)
        darknet = DarknetDetector(**net, input_size=416, conf_threshold=0.6)
        dark = _timed(video, rows, settings, darknet, max(1, args.repeat - 1))

        start = time.perf_counter()
        code = main(
            ["--bdd-root", str(root), "--labels", str(root / "labels.csv"), "--no-progress"]
            + ["--out", str(Path(tmp) / "store"), "--workers", "2", "--previews", "0"]
        )
        workers2 = (time.perf_counter() - start) / args.videos
        if code != 0:
            raise RuntimeError("prepare --workers 2 failed")

    no_detector = stages["keyframes"] + stages["heatmaps"] + stages["dynamics"]
    figures = {
        "video": f"1280x720 30 fps {args.duration_s:g} s mp4v, {len(rows)} segments",
        "keyframes_s": stages["keyframes"],
        "heatmaps_s": stages["heatmaps"],
        "dynamics_s": stages["dynamics"],
        "seconds_per_video_no_detector": no_detector,
        "process_video_wall_s": stages["wall"],
        "process_video_cpu_s": stages["cpu"],  # all threads; less sensitive to other jobs
        "read_every_frame_s": baseline,
        "keyframes_speedup_vs_read_every_frame": baseline / stages["keyframes"],
        "seconds_per_video_2_workers": workers2,
        "darknet_tiny_detect_s": dark["detect"],
        "darknet_tiny_seconds_per_video": dark["wall"],
    }
    figures["target_met"] = bool(workers2 <= 1.0)
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    main_benchmark()
