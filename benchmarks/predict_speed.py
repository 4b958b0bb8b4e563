"""Real-video speed: ``predict_video`` end to end on a real 1280x720 dashcam clip.

Decode, YOLOv3-tiny (COCO) on the 12 keyframes of every 4 s segment, heat maps, dynamics
and classification, as ``python -m envcomplex.predict`` runs them (decoding overlapped with
detection), timed over ``--rounds`` runs. One more run without the overlap gives each
stage's share of the time; the annotated video, which the command also writes, is timed
on its own. Each round also runs the same pipeline with the frame stretched to a square
network input (416x416, the baseline of ``keep_aspect``), so that the ratio of the two is
measured on the same machine state.

    python -m benchmarks.predict_speed --json docs/results/predict_speed.json

The clip defaults to ``../shared/data/real-dashcam/udacity-project-video-8s.mp4`` beside
the checkout, the detector's files to the cache that ``python -m envcomplex.detection.fetch
yolov3-tiny`` fills (else ``../shared/data/yolov3-tiny``).
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

from benchmarks._common import finish, parser
from envcomplex.annotate import write_annotated_video
from envcomplex.cli import at_least
from envcomplex.detection import make_detector
from envcomplex.detection.fetch import FetchError, model_files
from envcomplex.predict import Classifier, predict_video

_SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
DEFAULT_VIDEO = _SHARED / "real-dashcam" / "udacity-project-video-8s.mp4"
TARGET_S_PER_VIDEO_S = 0.2  # at least 5x faster than real time, on 2 cores


def _model_dir(given: Path | None) -> str | None:
    if given is not None:
        return str(given)
    try:
        model_files("yolov3-tiny")
        return None  # the cache has them
    except FetchError:
        return str(_SHARED / "yolov3-tiny")


def main(argv: list[str] | None = None) -> dict:
    p = parser("python -m benchmarks.predict_speed", __doc__.splitlines()[0])
    p.add_argument("--video", type=Path, default=DEFAULT_VIDEO, help="the dashcam clip")
    p.add_argument("--model-dir", type=Path, default=None, help="YOLOv3-tiny's files")
    p.add_argument("--classifier", default="complexity-sim", help="classifier name or path")
    p.add_argument(
        "--rounds", type=at_least(1), default=3, help="timed runs (the median is reported)"
    )
    p.add_argument(
        "--input-size",
        type=at_least(32),
        default=None,
        help="YOLOv3-tiny's input side [px] (default 416)",
    )
    args = p.parse_args(argv)
    try:
        extra = {} if args.input_size is None else {"input_size": args.input_size}
        detector = make_detector("yolov3-tiny", model_dir=_model_dir(args.model_dir), **extra)
        square = make_detector(  # the baseline: the frame stretched to a square input
            "yolov3-tiny", model_dir=_model_dir(args.model_dir), keep_aspect=False, **extra
        )
        classifier = Classifier.load(args.classifier)
        if not args.video.is_file():
            raise ValueError(f"--video {args.video}: no such file")
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None

    predict_video(args.video, detector, classifier)  # warm-up: OpenCV's DNN set-up, caches
    predict_video(args.video, square, classifier)
    walls, square_walls = [], []
    for _ in range(args.rounds):  # interleaved, so that both see the same machine
        start = time.perf_counter()
        result = predict_video(args.video, detector, classifier)
        walls.append(time.perf_counter() - start)
        start = time.perf_counter()
        square_result = predict_video(args.video, square, classifier)
        square_walls.append(time.perf_counter() - start)
    start = time.perf_counter()
    staged = predict_video(args.video, detector, classifier, prefetch=False)
    sequential = time.perf_counter() - start
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        write_annotated_video(staged, Path(tmp) / "annotated.mp4", classifier.simulator)
        annotate = time.perf_counter() - start

    video_s = result.duration_s
    wall = statistics.median(walls)
    stages = staged.seconds
    figures = {
        "video": args.video.name,
        "image_size": "x".join(map(str, result.image_size)),
        "video_seconds": video_s,
        "segments": len(result.segments),
        "keyframes": len(result.keyframes),
        "boxes": sum(len(d) for d in result.keyframes.values()),
        "detector": detector.description,
        "rounds": args.rounds,
        "wall_s": wall,
        "wall_s_rounds": walls,
        "seconds_per_video_second": wall / video_s,
        "target_seconds_per_video_second": TARGET_S_PER_VIDEO_S,
        "times_real_time": video_s / wall,
        "detector_ms_per_frame": 1e3 * stages["detect"] / len(staged.keyframes),
        "sequential_seconds_per_video_second": sequential / video_s,
        **{f"share_{k}": v / sequential for k, v in stages.items()},
        "share_other": 1 - sum(stages.values()) / sequential,
        "annotated_video_seconds_per_video_second": annotate / video_s,
        "square_input_seconds_per_video_second": statistics.median(square_walls) / video_s,
        "square_input_boxes": sum(len(d) for d in square_result.keyframes.values()),
        "speedup_over_square_input": statistics.median(square_walls) / wall,
    }
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    main()
