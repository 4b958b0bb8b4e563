"""``python -m envcomplex.predict``: dashcam videos in, a complexity level per 4 s out.

    python -m envcomplex.predict VIDEO [VIDEO ...] --out DIR [--info FILE | --bdd-root R]
        [--detector yolov3-tiny] [--classifier complexity-sim] [--stride-s 4]

Each video is cut into 4 s segments every ``--stride-s`` seconds. A segment's 12 keyframes
go through the detector, become heat maps (Algorithm 1), and are classified with 4 s of the
car's dynamics: from the video's BDD100K info file or generic dynamics CSV
(:mod:`envcomplex.data.tracks`: ``--info`` for one video, the video's own under
``--bdd-root``, else ``<stem>.json`` or ``<stem>.dynamics.csv`` beside it), else the
fallback, every dynamics channel at the classifier's training mean (``--speed-kmh`` sets
the speed instead). A clip shorter than 4 s is one partial segment. A segment whose input
lies outside what the classifier was trained on (its :class:`~envcomplex.reach.Reach`) is
flagged, with the reasons, in every output.

Per video, ``DIR/<stem>/`` gets ``segments.csv``, ``timeline.png``, ``annotated.mp4`` and
``summary.json`` (written last: a rerun skips the videos done). ``DIR/predict.json``
records the settings once (detector and its settings, classifier and its weights' SHA-256,
segment length, stride, the fallback): a rerun with any of them changed is refused with one
``error:`` line naming each, unless ``--fresh`` starts over. A video that cannot be read is
listed with its reason in ``predict.json`` and the others go on. :func:`predict_video` is
the Python API. Detection of one segment overlaps the decoding of the next
(:mod:`envcomplex.pipeline`).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

import envcomplex.sim.detectors  # noqa: F401  (registers the "oracle" and "yolo" detectors)
from envcomplex.annotate import plot_timeline, write_annotated_video
from envcomplex.classifier import SIMULATOR_WARNING, Classifier, fallback_dynamics
from envcomplex.cli import ArgumentParser, UsageError, make_out_dir, run
from envcomplex.data.bdd import find_videos
from envcomplex.data.keyframes import KeyframeReader, VideoError, probe_video
from envcomplex.data.labels import SEGMENT_S
from envcomplex.data.tracks import DynamicsError, DynamicsTrack, dynamics_beside, read_track
from envcomplex.detection import Detector, SceneDetector, make_detector
from envcomplex.detection.classes import canonical_class
from envcomplex.io import atomic_write_json, atomic_write_text
from envcomplex.jobs import Job, settings_record, start_over
from envcomplex.pipeline import detect_segments
from envcomplex.prediction import SegmentPrediction, VideoPrediction, segments_csv
from envcomplex.reach import heat_stats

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


def _segment_dynamics(
    track: DynamicsTrack | None,
    start_s: float,
    end_s: float,
    classifier: Classifier,
    fallback: np.ndarray,
) -> tuple[np.ndarray, str]:
    if track is None:
        return fallback, "fallback"
    steps = classifier.model.config.dynamics_steps
    try:
        dyn = track.window(start_s, end_s, classifier.rate_hz)
    except ValueError:  # DynamicsError: the file does not cover this segment
        return fallback, "fallback"
    if len(dyn) != steps:  # a partial segment: stretched over the classifier's window
        old = np.linspace(0, 1, len(dyn))
        new = np.linspace(0, 1, steps)
        dyn = np.column_stack([np.interp(new, old, dyn[:, j]) for j in range(dyn.shape[1])])
    return dyn.astype(np.float32), track.source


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
    dynamics: str | os.PathLike[str] | None = None,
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
        classifier: :meth:`Classifier.load`; where its weights carry a
            :class:`~envcomplex.reach.Reach`, each segment outside it says why.
        dynamics: the video's BDD100K info file or dynamics CSV
            (:mod:`envcomplex.data.tracks`), or None for the fallback dynamics.
        progress: called with ``(segments done, segments expected)`` after each segment.
        prefetch: decode the next segment while the current one is detected.

    Raises:
        VideoError: the video cannot be opened or not a frame decoded.
        DynamicsError: the dynamics file is unusable (named with the field or line).
        RuntimeError: the detector failed on a segment.
    """
    path = Path(video)
    probe = probe_video(path)
    track = None if dynamics is None else read_track(dynamics, config.accel_sign)
    fallback = fallback_dynamics(classifier.model, config.speed_mps)
    result = VideoPrediction(str(path), probe.fps, probe.n_frames, 0, (probe.width, probe.height))
    result.dynamics = f"{track.source} {dynamics}" if track else _fallback_words(config)
    reader = KeyframeReader(path, classifier.model.config.n_keyframes)
    run = _Pass(reader, detector, classifier, track, fallback, config, result, progress, prefetch)
    windows = segment_windows(probe.duration_s, config.segment_s, config.stride_s)
    if not run(windows):  # the header promised more than decodes: retry with what does
        n = _count_frames(path)
        if n == 0:
            raise VideoError(f"{path}: not a single frame can be decoded")
        result.skipped.clear()
        run(segment_windows(n / probe.fps, config.segment_s, config.stride_s))
    result.segments.sort(key=lambda s: s.start_s)
    return result


def _fallback_words(config: PredictConfig) -> str:
    if config.speed_mps is None:
        return "fallback: no dynamics file; every channel at the classifier's training mean"
    return f"fallback: no dynamics file; constant speed {config.speed_mps:g} m/s, no accelerations"


@dataclass
class _Pass:
    """One decoding pass of :func:`predict_video` over some windows."""

    reader: KeyframeReader
    detector: Detector
    classifier: Classifier
    track: DynamicsTrack | None
    fallback: np.ndarray
    config: PredictConfig
    result: VideoPrediction
    progress: Callable[[int, int], None] | None
    prefetch: bool

    def __call__(self, windows: list[tuple[float, float]]) -> int:
        """Classify ``windows``; returns how many segments the video held."""
        result, classifier, seconds = self.result, self.classifier, self.result.seconds
        reach = classifier.reach
        heat_size = tuple(reversed(classifier.model.config.heatmap_size))  # (W, H)
        parts = detect_segments(self.reader, windows, self.detector, heat_size,
                                video=Path(result.video).stem, seconds=seconds,
                                keyframes=result.keyframes, prefetch_ahead=self.prefetch)  # fmt: skip
        done = set()
        for part in parts:
            seg = part.frames
            if part.error is not None:
                raise RuntimeError(f"{result.video}: the detector failed at {seg.start_s:g} s: "
                                   f"{part.error}")  # fmt: skip
            done.add(seg.index)
            result.image_size = seg.image_size
            tick = time.perf_counter()
            dyn, source = _segment_dynamics(
                self.track, seg.start_s, seg.end_s, classifier, self.fallback
            )
            seconds["dynamics"] += time.perf_counter() - tick
            tick = time.perf_counter()
            probs, features = classifier.assess(part.heat, dyn)
            boxes = Counter(canonical_class(c) for d in part.found for c in d.categories)
            mass, peak = (float(v) for v in heat_stats(part.heat))
            outside = () if reach is None else tuple(reach.check(boxes, mass, peak, features))
            seconds["classify"] += time.perf_counter() - tick
            result.segments.append(
                SegmentPrediction(
                    start_s=seg.start_s,
                    end_s=seg.end_s,
                    partial=seg.end_s - seg.start_s < self.config.segment_s - 1e-6,
                    probs=probs,
                    level=int(np.argmax(probs)),
                    expected_level=float(probs @ np.arange(len(probs))),
                    frame_indices=tuple(int(i) for i in seg.frame_indices),
                    boxes=dict(boxes),
                    heat_mass=mass,
                    heat_peak=peak,
                    dynamics_source=source,
                    out_of_reach=outside,
                )
            )
            if self.progress is not None:
                self.progress(len(done), len(windows))
        result.frames_decoded = max(result.frames_decoded, self.reader.frames_read)
        for k, (start_s, end_s) in enumerate(windows):
            if k not in done:
                result.skipped.append(
                    {
                        "start_s": f"{start_s:g}",
                        "end_s": f"{end_s:g}",
                        "reason": f"the video ends at {self.reader.seconds_read:.2f} s",
                    }
                )
        return len(done)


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
        "out_of_reach": sum(bool(s.out_of_reach) for s in prediction.segments),
        "reach_checked": classifier.reach is not None,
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
    source.add_argument(
        "--info",
        type=Path,
        help="the dynamics of the one video given: a BDD100K info JSON or a dynamics CSV "
        "(default: <stem>.json or <stem>.dynamics.csv beside each video, if there is one)",
    )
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
        help="without dynamics: a constant speed [km/h] for the dynamics (default: every "
        "channel at the classifier's training mean)",
    )
    p.add_argument(
        "--fresh",
        action="store_true",
        help="start over: delete what --out holds and predict every video again (without it, "
        "a rerun skips the videos done, and other settings are refused)",
    )
    p.add_argument("--no-video", action="store_true", help="do not write annotated.mp4")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _jobs(args: argparse.Namespace) -> list[tuple[Path, Path | None]]:
    """(video, dynamics file or None) for every video the arguments name."""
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
        return [(v, info_of.get(v.stem) or dynamics_beside(v)) for v in args.videos]
    if not args.videos:
        raise ValueError("give at least one VIDEO, or --bdd-root")
    return [(v, dynamics_beside(v)) for v in args.videos]


@dataclass(frozen=True)
class _Run:
    """What the command runs with, checked before any video."""

    jobs: list[tuple[Path, Path | None]]
    detector: Detector
    detector_words: str
    classifier: Classifier
    config: PredictConfig
    settings: dict[str, Any]


def _setup(args: argparse.Namespace) -> _Run:
    from envcomplex.prepare import parse_detector_args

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
    words = getattr(detector, "description", args.detector)
    settings = settings_record(
        {
            "detector": args.detector,
            "detector_args": dict(detector_args),
            "detector_settings": words,
            "classifier": classifier.name,
            "classifier_sha256": classifier.weights_sha256,
            **asdict(config),
        }
    )
    return _Run(jobs, detector, words, classifier, config, settings)


def _recorded_settings(out: Path) -> dict[str, Any] | None:
    """The settings ``out`` was made with: its predict.json's, else a summary's (a folder
    of an older version), else None (a new folder)."""
    index = out / "predict.json"
    if index.is_file():
        recorded = json.loads(index.read_text()).get("settings")
        if recorded is not None:
            return recorded
    for summary_path in sorted(out.glob("*/summary.json")):
        return json.loads(summary_path.read_text()).get("settings", {})
    return None


def _announce(run_: _Run) -> None:
    classifier = run_.classifier
    print(f"detector: {run_.detector_words}")
    print(f"classifier: {classifier.describe()}")
    if classifier.simulator:
        print(f"note: {SIMULATOR_WARNING}")
    reach = classifier.reach
    if reach is None:
        print("reach: not measured for these weights; no segment is flagged as out of reach")
    else:
        print(f"reach: {reach.describe()}")


def _predict_one(run_: _Run, video: Path, dynamics: Path | None, folder: Path, args) -> dict:
    """Predict one video into ``folder``; returns its predict.json entry."""
    from tqdm import tqdm

    bar = tqdm(total=0, unit="segment", desc=folder.name, disable=args.no_progress, leave=False)

    def tick(n: int, total: int) -> None:
        bar.total = max(total, n)
        bar.n = n
        bar.refresh()

    classifier = run_.classifier
    try:
        prediction = predict_video(
            video, run_.detector, classifier, dynamics=dynamics, config=run_.config, progress=tick
        )
        if not prediction.segments:
            raise VideoError(f"{video}: no segment could be classified")
        atomic_write_text(folder / "segments.csv", segments_csv(prediction))
        plot_timeline(prediction, folder / "timeline.png", classifier.simulator)
        if not args.no_video:
            write_annotated_video(prediction, folder / "annotated.mp4", classifier.simulator)
        atomic_write_json(
            folder / "summary.json",
            summary(prediction, run_.detector_words, classifier, run_.settings),
        )
    except Exception as e:  # any failure of one video: listed, and the others go on
        known = isinstance(e, (VideoError, DynamicsError, RuntimeError))
        reason = str(e) if known else f"{video}: {type(e).__name__}: {e}"
        print(f"error: {reason}", file=sys.stderr)
        return {"video": str(video), "status": "failed", "reason": reason}
    finally:
        bar.close()
    levels = prediction.stats()["levels"]
    outside = sum(bool(s.out_of_reach) for s in prediction.segments)
    print(
        f"{folder.name}: {len(prediction.segments)} segments, levels 0-4 {levels}, "
        f"{outside} out of reach, {prediction.duration_s:.1f} s of video -> {folder}"
    )
    return {"video": str(video), "status": "done", "levels": levels, "out_of_reach": outside}


def _main(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    run_ = _setup(args)
    if args.fresh:  # start over: what --out held goes
        start_over(args.out, "predict.json")
    job = Job(
        args.out, "envcomplex.predict", run_.settings, fresh=args.fresh,
        remedy="use another --out, or --fresh to predict every video again",
        recorded=_recorded_settings(args.out),
    )  # fmt: skip
    _announce(run_)
    index: dict[str, Any] = {
        "command": shlex.join(
            [sys.executable, "-m", "envcomplex.predict", *(argv or sys.argv[1:])]
        ),
        "settings": run_.settings,
        "detector": run_.detector_words,
        "classifier": run_.classifier.describe(),
        "warning": SIMULATOR_WARNING if run_.classifier.simulator else None,
        "videos": {},
    }
    names = dict(zip(_output_names([v for v, _ in run_.jobs]), run_.jobs))
    pending = job.plan(names, key=str, done=lambda n: (args.out / n / "summary.json").is_file())
    for name, (video, dynamics) in names.items():
        if name not in pending:
            index["videos"][name] = {"video": str(video), "status": "done earlier"}
            continue
        entry = index["videos"][name] = _predict_one(run_, video, dynamics, args.out / name, args)
        if entry["status"] == "failed":
            job.fail(name, "error", entry["reason"])
        atomic_write_json(args.out / "predict.json", index)
    atomic_write_json(args.out / "predict.json", index)
    failed = len(job.failed())
    total = len(run_.jobs)
    print(
        f"wrote {args.out} ({total - failed} of {total} videos; predict.json lists them, "
        "skipped.csv the failed ones)"
    )
    return job.finish()


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m envcomplex.predict``: 0 when every video is done, 1 when some failed
    (each listed in ``skipped.csv`` and predict.json with its reason), 2 after one
    ``error:`` line for bad input (:class:`envcomplex.jobs.Job`)."""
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
