"""``python -m envcomplex.predict``: dashcam videos in, a complexity level per 4 s out.

    python -m envcomplex.predict VIDEO [VIDEO ...] --out DIR [--info JSON | --bdd-root R]
        [--detector yolov3-tiny] [--classifier complexity-sim] [--stride-s 4]

Each video is cut into 4 s segments every ``--stride-s`` seconds. A segment's 12 keyframes
go through the detector, become heat maps (Algorithm 1), and are classified with 4 s of the
car's dynamics: from the BDD100K info file when one is given (``--info``, or the video's
own under ``--bdd-root``), else the fallback, every dynamics channel at the classifier's
training mean (``--speed-kmh`` sets the speed instead). A clip shorter than 4 s is one
partial segment. Per video, ``DIR/<stem>/`` gets ``segments.csv``, ``timeline.png``,
``annotated.mp4`` and ``summary.json`` (written last: a rerun skips videos whose summary
has the same settings). A video that cannot be read is listed with its reason in
``DIR/predict.json`` and the others go on. :func:`predict_video` is the Python API.

Detection of one segment overlaps the decoding of the next (two threads; OpenCV's decoder
and DNN both release the GIL).
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import shlex
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from envcomplex.annotate import plot_timeline, write_annotated_video
from envcomplex.classifier import SIMULATOR_WARNING, Classifier, fallback_dynamics
from envcomplex.cli import ArgumentParser, UsageError, make_out_dir, run
from envcomplex.data.bdd import (
    BDDFormatError,
    BDDInfo,
    VehicleFrame,
    dynamics,
    estimate_frame,
    find_videos,
    read_info,
)
from envcomplex.data.keyframes import KeyframeReader, VideoError, probe_video
from envcomplex.data.labels import SEGMENT_S
from envcomplex.detection import Detector, SceneDetector, make_detector
from envcomplex.detection.labels import IndexedDetector
from envcomplex.heatmap import heat_maps
from envcomplex.io import atomic_write_json, atomic_write_text
from envcomplex.prediction import SegmentPrediction, VideoPrediction, segments_csv

# ---------------------------------------------------------------------------------------
# Settings


@dataclass(frozen=True)
class PredictConfig:
    """How videos are cut and what stands in for missing dynamics.

    Attributes:
        segment_s: segment length [s] (the classifier's window: 4 s).
        stride_s: time between segment starts [s]; less than ``segment_s`` overlaps them.
        speed_mps: the fallback's constant speed [m/s] when there is no info file; None
            puts every channel at the classifier's training mean.
        accel_sign: the info files' accelerometer convention (-1 for BDD100K's phones).
    """

    segment_s: float = SEGMENT_S
    stride_s: float = SEGMENT_S
    speed_mps: float | None = None
    accel_sign: float = -1.0

    def __post_init__(self) -> None:
        for name in ("segment_s", "stride_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
        if self.speed_mps is not None and not (
            np.isfinite(self.speed_mps) and 0 <= self.speed_mps < 100
        ):
            raise ValueError(f"speed_mps must lie in [0, 100) m/s, got {self.speed_mps!r}")


# ---------------------------------------------------------------------------------------
# One video


def segment_windows(
    duration_s: float, segment_s: float = SEGMENT_S, stride_s: float = SEGMENT_S
) -> list[tuple[float, float]]:
    """Every whole ``segment_s`` window starting at a multiple of ``stride_s``; one partial
    window ``(0, duration_s)`` when the clip is shorter than a segment."""
    if duration_s <= 0:
        return []
    if duration_s < segment_s:
        return [(0.0, float(duration_s))]
    n = int(np.floor((duration_s - segment_s) / stride_s + 1e-9)) + 1
    return [(k * stride_s, k * stride_s + segment_s) for k in range(n)]


def _prefetch(items: Iterator[Any], timer: dict[str, float], depth: int = 2) -> Iterator[Any]:
    """Run ``items`` in a thread ``depth`` ahead of the consumer; its time goes to
    ``timer["decode"]`` and its exceptions come out here."""
    done = object()
    slots: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def produce() -> None:
        try:
            while not stop.is_set():
                tick = time.perf_counter()
                item = next(items, done)
                timer["decode"] += time.perf_counter() - tick
                slots.put(item)
                if item is done:
                    return
        except BaseException as e:  # handed to the consumer
            slots.put(e)

    worker = threading.Thread(target=produce, daemon=True)
    worker.start()
    try:
        while True:
            item = slots.get()
            if item is done:
                return
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()
        while worker.is_alive():  # unblock a producer waiting on a full queue
            try:
                slots.get_nowait()
            except queue.Empty:
                worker.join(0.05)


def _segment_dynamics(
    info: tuple[BDDInfo, VehicleFrame] | None,
    start_s: float,
    end_s: float,
    classifier: Classifier,
    fallback: np.ndarray,
) -> tuple[np.ndarray, str]:
    if info is None:
        return fallback, "fallback"
    steps = classifier.model.config.dynamics_steps
    try:
        dyn = dynamics(info[0], start_s, end_s, classifier.rate_hz, info[1])
    except (BDDFormatError, ValueError):
        return fallback, "fallback"
    if len(dyn) != steps:  # a partial segment: stretched over the classifier's window
        old = np.linspace(0, 1, len(dyn))
        new = np.linspace(0, 1, steps)
        dyn = np.column_stack([np.interp(new, old, dyn[:, j]) for j in range(dyn.shape[1])])
    return dyn.astype(np.float32), "info"


def _count_frames(path: Path) -> int:
    import cv2

    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    n = 0
    try:
        while cap.grab():
            n += 1
    finally:
        cap.release()
    return n


def predict_video(
    video: str | os.PathLike[str],
    detector: Detector,
    classifier: Classifier,
    *,
    info: str | os.PathLike[str] | None = None,
    config: PredictConfig = PredictConfig(),
    progress: Callable[[int, int], None] | None = None,
    prefetch: bool = True,
) -> VideoPrediction:
    """Classify every segment of one video.

    Args:
        video: a video file OpenCV's FFmpeg backend reads (``.mp4``, ``.mov``, ...).
        detector: a :class:`~envcomplex.detection.Detector` that looks at pixels, or one
            that reads each keyframe's boxes from files (``labels``, for the simulator's
            datasets).
        classifier: :meth:`Classifier.load`.
        info: the video's BDD100K GPS/IMU info file, or None for the fallback dynamics.
        progress: called with ``(segments done, segments expected)`` after each segment.
        prefetch: decode the next segment while the current one is detected.

    Raises:
        VideoError: the video cannot be opened or not a frame decoded.
        BDDFormatError: the info file is unusable (named with the field).
    """
    path = Path(video)
    probe = probe_video(path)
    fps = probe.fps
    info_frame = None
    if info is not None:
        parsed = read_info(info)
        if parsed.timelapse:
            raise BDDFormatError(parsed.path, "timelapse", "a timelapse clip: no real time")
        info_frame = (parsed, estimate_frame(parsed, accel_sign=config.accel_sign))
    fallback = fallback_dynamics(classifier.model, config.speed_mps)
    result = VideoPrediction(str(path), fps, probe.n_frames, 0, (probe.width, probe.height))
    result.dynamics = f"info {info}" if info is not None else _fallback_words(config)
    heat_size = tuple(reversed(classifier.model.config.heatmap_size))  # (W, H)
    reader = KeyframeReader(path, classifier.model.config.n_keyframes)

    windows = segment_windows(probe.duration_s, config.segment_s, config.stride_s)
    found = _run_pass(reader, windows, detector, classifier, info_frame, fallback, heat_size,
                      config, result, progress, prefetch)  # fmt: skip
    if not found:  # the header promised more than decodes: retry with what does
        n = _count_frames(path)
        if n == 0:
            raise VideoError(f"{path}: not a single frame can be decoded")
        result.skipped.clear()
        windows = segment_windows(n / fps, config.segment_s, config.stride_s)
        _run_pass(reader, windows, detector, classifier, info_frame, fallback, heat_size,
                  config, result, progress, prefetch)  # fmt: skip
    result.segments.sort(key=lambda s: s.start_s)
    return result


def _fallback_words(config: PredictConfig) -> str:
    if config.speed_mps is None:
        return "fallback: no info file; every channel at the classifier's training mean"
    return f"fallback: no info file; constant speed {config.speed_mps:g} m/s, no accelerations"


def _run_pass(
    reader: KeyframeReader,
    windows: list[tuple[float, float]],
    detector: Detector,
    classifier: Classifier,
    info: tuple[BDDInfo, VehicleFrame] | None,
    fallback: np.ndarray,
    heat_size: tuple[int, int],
    config: PredictConfig,
    result: VideoPrediction,
    progress: Callable[[int, int], None] | None,
    prefetch: bool,
) -> int:
    """One decoding pass over ``windows``; returns how many segments it classified."""
    seconds = result.seconds
    by_index = isinstance(detector, IndexedDetector)  # boxes from files (``labels``)
    segments: Iterable[Any] = reader.segments(windows, pixels=not by_index)
    if prefetch:
        segments = _prefetch(iter(segments), seconds)
    else:
        segments = _timed(iter(segments), seconds)
    done = set()
    for seg in segments:
        done.add(seg.index)
        result.image_size = seg.image_size
        tick = time.perf_counter()
        todo = sorted({int(i) for i in seg.frame_indices} - set(result.keyframes))
        if todo and by_index:
            new = detector.detect_at(Path(result.video).stem, todo)
        elif todo:
            frame_of = {int(i): f for i, f in zip(seg.frame_indices, seg.frames)}
            new = detector.detect([frame_of[i] for i in todo])
        result.keyframes.update(zip(todo, new if todo else []))
        found = [result.keyframes[int(i)] for i in seg.frame_indices]
        seconds["detect"] += time.perf_counter() - tick

        tick = time.perf_counter()
        heat = heat_maps(
            [d.boxes for d in found], [d.categories for d in found], seg.image_size, heat_size
        )
        seconds["heatmaps"] += time.perf_counter() - tick
        tick = time.perf_counter()
        dyn, source = _segment_dynamics(info, seg.start_s, seg.end_s, classifier, fallback)
        seconds["dynamics"] += time.perf_counter() - tick
        tick = time.perf_counter()
        probs = classifier.probabilities(heat, dyn)
        seconds["classify"] += time.perf_counter() - tick

        result.segments.append(
            SegmentPrediction(
                start_s=seg.start_s,
                end_s=seg.end_s,
                partial=seg.end_s - seg.start_s < config.segment_s - 1e-6,
                probs=probs,
                level=int(np.argmax(probs)),
                expected_level=float(probs @ np.arange(len(probs))),
                frame_indices=tuple(int(i) for i in seg.frame_indices),
                boxes=dict(Counter(c for d in found for c in d.categories)),
                heat_mass=float(heat.sum(axis=(1, 2)).mean()),
                heat_peak=float(heat.max()),
                dynamics_source=source,
            )
        )
        if progress is not None:
            progress(len(done), len(windows))
    result.frames_decoded = max(result.frames_decoded, reader.frames_read)
    for k, (start_s, end_s) in enumerate(windows):
        if k not in done:
            result.skipped.append(
                {
                    "start_s": f"{start_s:g}",
                    "end_s": f"{end_s:g}",
                    "reason": f"the video ends at {reader.seconds_read:.2f} s",
                }
            )
    return len(done)


def _timed(items: Iterator[Any], timer: dict[str, float]) -> Iterator[Any]:
    while True:
        tick = time.perf_counter()
        item = next(items, None)
        timer["decode"] += time.perf_counter() - tick
        if item is None:
            return
        yield item


# ---------------------------------------------------------------------------------------
# Files


def summary(
    prediction: VideoPrediction, detector: str, classifier: Classifier, settings: dict[str, Any]
) -> dict[str, Any]:
    """``summary.json``: what was run on the video and what came out."""
    return {
        "video": prediction.video,
        "detector": detector,
        "classifier": classifier.name,
        "classifier_trained_on": classifier.trained_on,
        "warning": SIMULATOR_WARNING if classifier.simulator else None,
        "dynamics": prediction.dynamics,
        "settings": settings,
        "fps": prediction.fps,
        "header_frames": prediction.header_frames,
        "frames_decoded": prediction.frames_decoded,
        "duration_s": prediction.duration_s,
        "image_size": list(prediction.image_size),
        "segments": len(prediction.segments),
        "skipped": prediction.skipped,
        "stats": prediction.stats(),
        "seconds": prediction.seconds,
    }


def _output_names(videos: Sequence[Path]) -> list[str]:
    """A folder name per video: its stem, with the suffix added where two stems clash."""
    stems = Counter(v.stem for v in videos)
    return [v.stem if stems[v.stem] == 1 else f"{v.stem}-{v.suffix.lstrip('.')}" for v in videos]


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="python -m envcomplex.predict",
        description="Predict the driving-environment complexity (0..4) of every 4 s of "
        "dashcam videos.",
    )
    p.add_argument("videos", nargs="*", type=Path, help="video files (.mp4, .mov, ...)")
    p.add_argument("--out", type=Path, required=True, help="output folder, one folder per video")
    source = p.add_mutually_exclusive_group()
    source.add_argument("--info", type=Path, help="the BDD100K info JSON of the one video given")
    source.add_argument(
        "--bdd-root",
        type=Path,
        help="BDD100K root: each video's info file is looked up there; with no VIDEO, "
        "every video under it is predicted",
    )
    p.add_argument("--detector", default="yolov3-tiny", help="detector backend")
    p.add_argument(
        "--detector-arg",
        action="append",
        default=[],
        metavar="K=V",
        help="detector argument, repeatable (yolov3-tiny: model_dir=, conf_threshold=, "
        "classes=road|all|car,person,...)",
    )
    p.add_argument(
        "--classifier", default="complexity-sim", help="shipped classifier name or .safetensors"
    )
    p.add_argument("--stride-s", type=float, default=SEGMENT_S, help="time between segments [s]")
    p.add_argument(
        "--speed-kmh",
        type=float,
        default=None,
        help="without an info file: a constant speed [km/h] for the dynamics (default: every "
        "channel at the classifier's training mean)",
    )
    p.add_argument("--no-video", action="store_true", help="do not write annotated.mp4")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _jobs(args: argparse.Namespace) -> list[tuple[Path, Path | None]]:
    """(video, info or None) for every video the arguments name."""
    if args.info is not None:
        if len(args.videos) != 1:
            raise ValueError(f"--info is for one video; {len(args.videos)} given")
        if not args.info.is_file():
            raise ValueError(f"--info {args.info}: no such file")
        return [(args.videos[0], args.info)]
    if args.bdd_root is not None:
        if not args.bdd_root.is_dir():
            raise ValueError(f"--bdd-root {args.bdd_root}: no such folder")
        known = find_videos(args.bdd_root)
        if not args.videos:
            if not known:
                raise ValueError(f"--bdd-root {args.bdd_root}: no videos under videos/")
            return [(v.video_path, v.info_path) for v in known]
        info_of = {v.name: v.info_path for v in known}
        return [(v, info_of.get(v.stem)) for v in args.videos]
    if not args.videos:
        raise ValueError("give at least one VIDEO, or --bdd-root")
    return [(v, None) for v in args.videos]


def _main(argv: Sequence[str] | None) -> int:
    from tqdm import tqdm

    from envcomplex.prepare import parse_detector_args

    args = build_parser().parse_args(argv)
    try:
        config = PredictConfig(
            stride_s=args.stride_s,
            speed_mps=None if args.speed_kmh is None else args.speed_kmh / 3.6,
        )
        jobs = _jobs(args)
        detector_args = parse_detector_args(args.detector_arg)
        detector = make_detector(args.detector, **dict(detector_args))
        if isinstance(detector, SceneDetector):
            raise ValueError(f"detector {args.detector!r} reads a simulator, not video pixels")
        classifier = Classifier.load(args.classifier)
        make_out_dir(args.out)
    except (ValueError, TypeError, FileNotFoundError) as e:
        raise UsageError(str(e)) from None
    detector_words = getattr(detector, "description", args.detector)
    print(f"detector: {detector_words}")
    print(f"classifier: {classifier.describe()}")
    if classifier.simulator:
        print(f"note: {SIMULATOR_WARNING}")
    settings = {
        "detector": args.detector,
        "detector_args": dict(detector_args),
        "classifier": classifier.name,
        **asdict(config),
    }
    index: dict[str, Any] = {
        "command": shlex.join(
            [sys.executable, "-m", "envcomplex.predict", *(argv or sys.argv[1:])]
        ),
        "detector": detector_words,
        "classifier": classifier.describe(),
        "warning": SIMULATOR_WARNING if classifier.simulator else None,
        "videos": {},
    }
    failed = 0
    names = _output_names([v for v, _ in jobs])
    for (video, info), name in zip(jobs, names):
        folder = args.out / name
        done = folder / "summary.json"
        if done.is_file() and json.loads(done.read_text()).get("settings") == settings:
            index["videos"][name] = {"video": str(video), "status": "done earlier"}
            continue
        bar = tqdm(total=0, unit="segment", desc=name, disable=args.no_progress, leave=False)

        def tick(n: int, total: int, bar: tqdm = bar) -> None:
            bar.total = max(total, n)
            bar.n = n
            bar.refresh()

        try:
            prediction = predict_video(
                video, detector, classifier, info=info, config=config, progress=tick
            )
            if not prediction.segments:
                raise VideoError(f"{video}: no segment could be classified")
            atomic_write_text(folder / "segments.csv", segments_csv(prediction))
            plot_timeline(prediction, folder / "timeline.png", classifier.simulator)
            if not args.no_video:
                write_annotated_video(prediction, folder / "annotated.mp4", classifier.simulator)
            atomic_write_json(done, summary(prediction, detector_words, classifier, settings))
        except Exception as e:  # any failure of one video: listed, and the others go on
            failed += 1
            reason = (
                str(e)
                if isinstance(e, (VideoError, BDDFormatError))
                else (f"{video}: {type(e).__name__}: {e}")
            )
            print(f"error: {reason}", file=sys.stderr)
            index["videos"][name] = {"video": str(video), "status": "failed", "reason": reason}
            continue
        finally:
            bar.close()
        levels = prediction.stats()["levels"]
        index["videos"][name] = {"video": str(video), "status": "done", "levels": levels}
        print(
            f"{name}: {len(prediction.segments)} segments, levels 0-4 {levels}, "
            f"{prediction.duration_s:.1f} s of video -> {folder}"
        )
        atomic_write_json(args.out / "predict.json", index)
    atomic_write_json(args.out / "predict.json", index)
    print(f"wrote {args.out} ({len(jobs) - failed} of {len(jobs)} videos; predict.json lists them)")
    if failed == len(jobs):
        return 2
    return 1 if failed else 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m envcomplex.predict``: 0 when every video is done, 1 when some failed
    (each listed in predict.json with its reason), 2 when all failed or after one
    ``error:`` line for bad input."""
    return run(_main, argv)


__all__ = [
    "SIMULATOR_WARNING",
    "Classifier",
    "PredictConfig",
    "SegmentPrediction",
    "VideoPrediction",
    "build_parser",
    "fallback_dynamics",
    "main",
    "predict_video",
    "segment_windows",
    "segments_csv",
    "summary",
]

if __name__ == "__main__":
    raise SystemExit(main())
