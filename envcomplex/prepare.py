"""``python -m envcomplex.prepare``: BDD100K videos and labels -> a sample store.

For every video: the labelled 4 s segments (:mod:`envcomplex.data.labels`), their 12
keyframes in one decoding pass (:mod:`envcomplex.data.keyframes`), a detector's boxes
(:func:`envcomplex.detection.make_detector`), the heat maps of Algorithm 1
(:func:`envcomplex.heatmap.heat_maps`) and the dynamics from the GPS/IMU info file
(:mod:`envcomplex.data.bdd`), written as one shard per video
(:class:`envcomplex.data.samples.SampleWriter`).

    python -m envcomplex.prepare --bdd-root R --labels L --detector NAME \\
        [--detector-arg K=V ...] --out STORE [--workers N]

A rerun skips the videos already in the store (resuming an interrupted run; labels edited
since then need a new ``--out``), and refuses a store made with another detector. Every
video or segment that did not become a sample is listed in ``STORE/skipped.csv``
(``video,start_s,end_s,reason,detail``), rewritten atomically every few seconds, at the end
and on Ctrl-C; the reasons are ``no info``, ``empty info``, ``bad info``,
``unreadable video``, ``too short``, ``unlabelled``, ``bad segment``, ``detector failure``
and ``internal error``. ``STORE/prepare.json`` holds the counts and the time per stage, and
``STORE/previews/<video>.png`` shows keyframes of the first few videos with their boxes and
heat maps, to check the detector (or the box files) at a glance.
The exit code is non-zero only when the store ends up empty.
"""

from __future__ import annotations

import argparse
import csv
import io
import logging
import multiprocessing
import shlex
import sys
import time
import traceback
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from envcomplex.cli import ArgumentParser, UsageError, at_least, run
from envcomplex.data.bdd import (
    BDDFormatError,
    BDDVideo,
    EmptyInfoError,
    VehicleFrame,
    dynamics,
    estimate_frame,
    find_videos,
    read_info,
)
from envcomplex.data.keyframes import N_KEYFRAMES, KeyframeReader, SegmentFrames, VideoError
from envcomplex.data.labels import SEGMENT_S, SegmentLabel, read_labels
from envcomplex.data.samples import Sample, SampleStore, SampleStoreError, SampleWriter, StoreSpec
from envcomplex.detection import Detection, Detector, make_detector
from envcomplex.detection.labels import IndexedDetector
from envcomplex.heatmap import heat_maps, render_overlay
from envcomplex.io import atomic_write_bytes, atomic_write_json, atomic_write_text

log = logging.getLogger(__name__)

SKIPPED_COLUMNS = ("video", "start_s", "end_s", "reason", "detail")
_SAVE_EVERY_S = 2.0  # skipped.csv is rewritten at most this often, and at the end [s]
STAGES = ("dynamics", "keyframes", "detect", "heatmaps")  # seconds spent in each


@dataclass(frozen=True)
class PrepareSettings:
    """What every video is processed with (the parts of the command a worker needs).

    Attributes:
        detector, detector_args: the backend and its ``K=V`` arguments.
        heatmap_size: ``(W, H)`` of the heat maps.
        rate_hz: dynamics samples per second.
        segment_s: the sample length; labelled rows of another length are skipped.
        n_keyframes: keyframes per segment.
        accel_sign: the accelerometer convention (-1 for BDD100K's phones).
    """

    detector: str = "none"
    detector_args: tuple[tuple[str, str], ...] = ()
    heatmap_size: tuple[int, int] = (128, 72)
    rate_hz: float = 10.0
    segment_s: float = SEGMENT_S
    n_keyframes: int = N_KEYFRAMES
    accel_sign: float = -1.0

    @property
    def spec(self) -> StoreSpec:
        w, h = self.heatmap_size
        n_dyn = int(round(self.segment_s * self.rate_hz))
        return StoreSpec((self.n_keyframes, h, w), (n_dyn, 4), self.rate_hz)

    def make_detector(self) -> Detector:
        return make_detector(self.detector, **dict(self.detector_args))


@dataclass
class VideoResult:
    """What processing one video gave: its samples, what was skipped and why, the times."""

    video: str
    samples: list[Sample] = field(default_factory=list)
    skipped: list[dict[str, str]] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))
    preview_png: bytes | None = None

    def skip(self, row: SegmentLabel | None, reason: str, detail: str) -> None:
        self.skipped.append(
            {
                "video": self.video,
                "start_s": "" if row is None else f"{row.start_s:g}",
                "end_s": "" if row is None else f"{row.end_s:g}",
                "reason": reason,
                "detail": detail,
            }
        )


def preview_strip(
    frames: Sequence[np.ndarray],
    found: Sequence[Detection],
    heat: np.ndarray,
    picks: Sequence[int] = (0, 4, 8, 11),
    width: int = 320,
) -> np.ndarray:
    """Keyframes side by side, each with its boxes drawn and its heat map blended in (BGR)."""
    tiles = []
    font = cv2.FONT_HERSHEY_SIMPLEX
    for k in picks:
        tile = render_overlay(np.ascontiguousarray(frames[k]), heat[k], alpha=0.45)
        scale = width / tile.shape[1]
        h = max(int(round(tile.shape[0] * scale)), 1)
        tile = cv2.resize(tile, (width, h), interpolation=cv2.INTER_AREA)
        for box, category in zip(found[k].boxes * scale, found[k].categories):
            x1, y1, x2, y2 = (int(round(v)) for v in box)
            cv2.rectangle(tile, (x1, y1), (x2, y2), (0, 255, 0), 1)
            cv2.putText(tile, category, (x1 + 2, max(y1 - 3, 10)), font, 0.4, (0, 255, 0), 1)
        cv2.putText(tile, f"keyframe {k}", (4, h - 6), font, 0.4, (255, 255, 255), 1)
        tiles.append(tile)
    return np.concatenate(tiles, axis=1)


def _blank_frames(seg: SegmentFrames) -> list[np.ndarray]:
    """Read-only black frames of the right size, for detectors that ignore pixels."""
    w, h = seg.image_size
    return [np.broadcast_to(np.zeros(1, np.uint8), (h, w, 3))] * len(seg.frame_indices)


def _sample(
    video: BDDVideo,
    row: SegmentLabel,
    settings: PrepareSettings,
    seg: SegmentFrames,
    found: list[Detection],
    heat: np.ndarray,
    dyn: np.ndarray,
    frame: VehicleFrame,
) -> Sample:
    return Sample(
        heatmaps=heat,
        dynamics=dyn,
        label=int(row.complexity),
        group=video.name,
        meta={
            "video": video.name,
            "split": video.split,
            "start_s": row.start_s,
            "end_s": row.end_s,
            "detector": settings.detector,
            "driving": int(row.driving),
            "n_boxes": [len(d) for d in found],
            "frame_indices": seg.frame_indices.tolist(),
            "image_size": list(seg.image_size),
            "vehicle_frame": frame.to_json(),
        },
    )


def process_video(
    video: BDDVideo,
    rows: Sequence[SegmentLabel],
    settings: PrepareSettings,
    detector: Detector,
    preview: bool = False,
) -> VideoResult:
    """Turn one video's labelled segments into samples; never raises for bad data.

    With ``preview``, ``result.preview_png`` shows the first sample (:func:`preview_strip`).
    """
    result = VideoResult(video.name)
    if not rows:
        result.skip(None, "unlabelled", "no rows in the labels file")
        return result
    todo = []
    for row in rows:
        if row.complexity is None:
            result.skip(row, "unlabelled", "complexity is empty")
        elif abs(row.end_s - row.start_s - settings.segment_s) > 1e-6:
            result.skip(
                row,
                "bad segment",
                f"{row.end_s - row.start_s:g} s long, samples are {settings.segment_s:g} s",
            )
        else:
            todo.append(row)
    if not todo:
        return result

    tick = time.perf_counter()
    if video.info_path is None:
        for row in todo:
            result.skip(row, "no info", "no info file for this video")
        return result
    try:
        info = read_info(video.info_path)
        if info.timelapse:
            raise BDDFormatError(
                info.path, "timelapse", "a timelapse clip: video time is not real time"
            )
        frame = estimate_frame(info, accel_sign=settings.accel_sign)
    except BDDFormatError as e:
        reason = "empty info" if isinstance(e, EmptyInfoError) else "bad info"
        for row in todo:
            result.skip(row, reason, str(e))
        return result
    result.seconds["dynamics"] += time.perf_counter() - tick

    done: set[int] = set()
    try:
        reader = KeyframeReader(video.video_path, settings.n_keyframes)
        segments = iter(
            reader.segments(
                [(row.start_s, row.end_s) for row in todo], detector.needs_pixels or preview
            )
        )
        while True:
            tick = time.perf_counter()
            seg = next(segments, None)
            result.seconds["keyframes"] += time.perf_counter() - tick
            if seg is None:
                break
            done.add(seg.index)
            row = todo[seg.index]
            tick = time.perf_counter()
            try:
                dyn = dynamics(info, row.start_s, row.end_s, settings.rate_hz, frame)
            except BDDFormatError as e:
                result.skip(row, "bad info", str(e))
                continue
            finally:
                result.seconds["dynamics"] += time.perf_counter() - tick
            tick = time.perf_counter()
            try:
                if isinstance(detector, IndexedDetector):
                    found = detector.detect_at(video.name, seg.frame_indices.tolist())
                else:
                    found = detector.detect(seg.frames or _blank_frames(seg))
                if len(found) != len(seg.frame_indices):
                    raise ValueError(f"{len(found)} detections for {len(seg.frame_indices)} frames")
            except Exception as e:  # any backend, any failure: listed, and the run goes on
                result.skip(row, "detector failure", f"{type(e).__name__}: {e}")
                continue
            finally:
                result.seconds["detect"] += time.perf_counter() - tick
            tick = time.perf_counter()
            heat = heat_maps(
                [d.boxes for d in found],
                [d.categories for d in found],
                seg.image_size,
                settings.heatmap_size,
            )
            result.seconds["heatmaps"] += time.perf_counter() - tick
            result.samples.append(_sample(video, row, settings, seg, found, heat, dyn, frame))
            if preview and result.preview_png is None:
                ok, png = cv2.imencode(".png", preview_strip(seg.frames, found, heat))
                result.preview_png = png.tobytes() if ok else None
    except VideoError as e:
        for k, row in enumerate(todo):
            if k not in done:
                result.skip(row, "unreadable video", str(e))
        return result
    for k, row in enumerate(todo):
        if k not in done:
            result.skip(
                row,
                "too short",
                f"the video ends at {reader.seconds_read:.2f} s (short or truncated)",
            )
    result.samples.sort(key=lambda s: s.meta["start_s"])
    return result


_WORKER: tuple[PrepareSettings, Detector] | None = None


def _init_worker(settings: PrepareSettings) -> None:
    global _WORKER
    _WORKER = (settings, settings.make_detector())


def _run(task: tuple[BDDVideo, list[SegmentLabel], bool]) -> VideoResult:
    video, rows, preview = task
    if _WORKER is None:
        raise RuntimeError("prepare worker used before _init_worker")
    settings, detector = _WORKER
    try:
        return process_video(video, rows, settings, detector, preview)
    except Exception as e:  # a bug must not lose the other videos
        result = VideoResult(video.name)
        for row in rows:
            result.skip(row, "internal error", f"{type(e).__name__}: {e}")
        log.error("%s failed:\n%s", video.name, traceback.format_exc())
        return result


def _read_skipped(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        return [dict(row) for row in csv.DictReader(f)]


def _write_skipped(path: Path, rows: list[dict[str, str]]) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, SKIPPED_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(sorted(rows, key=lambda r: (r["video"], float(r["start_s"] or -1))))
    atomic_write_text(path, buffer.getvalue())


def parse_detector_args(items: Sequence[str]) -> tuple[tuple[str, str], ...]:
    """``["K=V", ...]`` -> ``(("K", "V"), ...)``; raises ValueError naming a bad item."""
    pairs = []
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--detector-arg {item!r} is not K=V")
        pairs.append((key.strip(), value))
    return tuple(pairs)


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="python -m envcomplex.prepare",
        description="Turn BDD100K videos, info files and complexity labels into a sample store.",
    )
    p.add_argument("--bdd-root", type=Path, required=True, help="BDD100K root (videos/, info/)")
    p.add_argument("--labels", type=Path, required=True, help="labels CSV (video,start_s,...)")
    p.add_argument("--out", type=Path, required=True, help="the sample store to write or resume")
    p.add_argument(
        "--detector", default="none", help="detector backend (none, yolov3-tiny, darknet, labels)"
    )
    p.add_argument(
        "--detector-arg",
        action="append",
        default=[],
        metavar="K=V",
        help="detector argument, repeatable (yolov3-tiny: model_dir=, conf_threshold=, classes=; "
        "darknet: cfg=, weights=, names=; labels: "
        "boxes_dir=, default BDD_ROOT/boxes)",
    )
    p.add_argument("--workers", type=at_least(1), default=1, help="processes working on videos")
    p.add_argument("--split", action="append", help="only this split (repeatable); default all")
    p.add_argument("--rate-hz", type=float, default=10.0, help="dynamics rate [Hz]")
    p.add_argument(
        "--accel-sign",
        type=float,
        default=-1.0,
        choices=(-1.0, 1.0),
        help="-1: the phone reports gravity pointing down (BDD100K); +1: the other convention",
    )
    p.add_argument(
        "--previews",
        type=int,
        default=5,
        help="write STORE/previews/<video>.png (keyframes, boxes, heat) for this many videos",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _main(argv: list[str] | None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    try:
        detector_args = parse_detector_args(args.detector_arg)
        if args.detector == "labels" and "boxes_dir" not in dict(detector_args):
            detector_args += (("boxes_dir", str(args.bdd_root / "boxes")),)
        settings = PrepareSettings(
            args.detector, detector_args, rate_hz=args.rate_hz, accel_sign=args.accel_sign
        )
        detector = settings.make_detector()  # bad arguments fail here, before any work
        everything = find_videos(args.bdd_root)  # labels may name videos of other splits
        labels = read_labels(args.labels, {v.name for v in everything})
        videos = [v for v in everything if args.split is None or v.split in args.split]
    except (ValueError, TypeError) as e:
        raise UsageError(str(e)) from None
    if not videos:
        raise UsageError(f"--bdd-root {args.bdd_root}: no videos under videos/")
    attrs = {
        "detector": settings.detector,
        "detector_args": dict(settings.detector_args),
        "bdd_root": str(args.bdd_root.resolve()),
        "labels": str(args.labels.resolve()),
        "segment_s": settings.segment_s,
        "accel_sign": settings.accel_sign,
    }
    try:
        old = SampleStore(args.out).attrs if (args.out / "manifest.json").is_file() else {}
        writer = SampleWriter(args.out, settings.spec)
    except SampleStoreError as e:
        raise UsageError(str(e)) from None
    for key in ("detector", "detector_args"):
        if key in old and old[key] != attrs[key]:
            raise UsageError(
                f"{args.out} was made with {key} {old[key]!r}, not {attrs[key]!r}; "
                "use another --out"
            )
    writer.set_attrs(
        **attrs,
        command=shlex.join([sys.executable, "-m", "envcomplex.prepare", *(argv or sys.argv[1:])]),
    )

    rows_of: dict[str, list[SegmentLabel]] = {}
    for row in labels:
        rows_of.setdefault(row.video, []).append(row)
    pending = [v for v in videos if not writer.has_shard(v.name)]
    pending_names = {v.name for v in pending}
    skipped_path = args.out / "skipped.csv"
    skipped = [r for r in _read_skipped(skipped_path) if r["video"] not in pending_names]
    hopeful = [  # videos likely to give samples get the previews
        v.name
        for v in pending
        if v.info_path is not None
        and any(r.complexity is not None for r in rows_of.get(v.name, []))
    ][: max(args.previews, 0)]
    tasks = [(v, rows_of.get(v.name, []), v.name in hopeful) for v in pending]

    from tqdm import tqdm

    seconds = dict.fromkeys(STAGES, 0.0)
    written = 0
    start = last_saved = time.perf_counter()
    bar = tqdm(total=len(tasks), unit="video", disable=args.no_progress, desc="prepare")
    pool = None
    try:
        if args.workers == 1 or len(tasks) <= 1:
            global _WORKER
            _WORKER = (settings, detector)
            results = map(_run, tasks)
        else:
            context = multiprocessing.get_context("spawn")
            pool = context.Pool(args.workers, initializer=_init_worker, initargs=(settings,))
            results = pool.imap(_run, tasks, chunksize=1)
        for result in results:
            if result.samples:
                written += writer.write_shard(result.video, result.samples)
            if result.preview_png is not None:
                atomic_write_bytes(
                    args.out / "previews" / f"{result.video}.png", result.preview_png
                )
            skipped += result.skipped
            for stage, value in result.seconds.items():
                seconds[stage] += value
            if time.perf_counter() - last_saved >= _SAVE_EVERY_S:
                _write_skipped(skipped_path, skipped)
                last_saved = time.perf_counter()
            bar.update(1)
            bar.set_postfix(samples=written, skipped=len(skipped))
    finally:
        bar.close()
        if pool is not None:
            pool.terminate()
            pool.join()
        _write_skipped(skipped_path, skipped)  # also when interrupted: nothing is lost
    total = len(SampleStore(args.out))
    reasons = Counter(r["reason"] for r in skipped)
    summary = {
        "videos": len(videos),
        "videos_processed": len(tasks),
        "videos_resumed": len(videos) - len(tasks),
        "samples_written": written,
        "samples_in_store": total,
        "skipped": dict(sorted(reasons.items())),
        "seconds": {**seconds, "wall": time.perf_counter() - start},
        "workers": args.workers,
    }
    atomic_write_json(args.out / "prepare.json", summary)
    shown = ", ".join(f"{k}: {n}" for k, n in sorted(reasons.items())) or "none"
    print(
        f"{written} samples from {len(tasks)} videos ({len(videos) - len(tasks)} already done); "
        f"{total} in the store; skipped {shown}"
    )
    print(f"wrote {args.out} (skipped.csv lists what did not become a sample)")
    return 0 if total else 1


def main(argv: list[str] | None = None) -> int:
    """``python -m envcomplex.prepare``: 0 when the store holds samples, 1 when it holds
    none, 2 after one ``error:`` line for bad input."""
    return run(_main, argv)


__all__ = [
    "PrepareSettings",
    "VideoResult",
    "main",
    "parse_detector_args",
    "preview_strip",
    "process_video",
]

if __name__ == "__main__":
    raise SystemExit(main())
