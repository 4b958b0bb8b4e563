"""``python -m envcomplex.prepare``: videos and complexity labels -> a sample store.

    python -m envcomplex.prepare (--bdd-root R | --videos DIR) --labels L --detector NAME \\
        [--detector-arg K=V ...] --out STORE [--workers N]

The videos are a BDD100K root (``videos/<split>/``, ``info/<split>/``) or any folder of
``.mp4``/``.mov`` files, searched recursively and named by their stem, as ``labels serve
--videos`` names them (:mod:`envcomplex.data.sources`). For every video: the labelled 4 s
segments (:mod:`envcomplex.data.labels`), their 12 keyframes in one decoding pass, a
detector's boxes and the heat maps of Algorithm 1 (:mod:`envcomplex.pipeline`), and the
dynamics, written as one shard per video (:class:`envcomplex.data.samples.SampleWriter`).

Dynamics come from the video's BDD100K info file, else from a generic ``<stem>.dynamics.csv``
beside it (:mod:`envcomplex.data.tracks`), else from nowhere: the sample is then kept with
its dynamics source ``"none"``, and training gives it the training mean in their place, the
stand-in ``predict`` gives a video without dynamics (``--require-dynamics`` skips it
instead). A segment its file does not cover is treated the same way; a file that cannot be
read skips its video. Every sample records where its dynamics came from.

A rerun resumes: videos already in the store are skipped. Every setting that shapes a
sample (detector and its arguments and settings, accel sign, rate, segment length,
keyframes, heat-map size, the labels file's SHA-256, ``--require-dynamics``) is recorded in
``STORE/job.json`` and the manifest, and a rerun with any of them changed is refused with
one ``error:`` line naming each (:class:`envcomplex.jobs.Job`). Every video or segment that
did not become a sample is listed in ``STORE/skipped.csv`` (``item,part,outcome,reason,
detail``; ``part`` the segment, ``12-16``), rewritten atomically every few seconds, at the
end and on Ctrl-C. The reasons are ``unreadable video``, ``detector failure`` and
``internal error`` (outcome ``failed``), and ``no dynamics`` (with ``--require-dynamics``),
``bad info``, ``bad dynamics``, ``too short``, ``unlabelled`` and ``bad segment``
(``skipped``: what the input says). ``STORE/prepare.json`` holds the counts (dynamics
sources included) and the time per stage, and ``STORE/previews/<video>.png`` shows
keyframes of the first few videos with their boxes and heat maps, to check the detector at
a glance. Exit code 0, 1 when a video failed or the store ends up empty, 2 for bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import logging
import multiprocessing
import os
import shlex
import sys
import time
import traceback
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

import envcomplex.sim.detectors  # noqa: F401  (registers the "oracle" and "yolo" detectors)
from envcomplex.cli import ArgumentParser, UsageError, at_least, run
from envcomplex.data.keyframes import N_KEYFRAMES, KeyframeReader, VideoError
from envcomplex.data.labels import SEGMENT_S, SegmentLabel, read_labels
from envcomplex.data.samples import (
    NO_DYNAMICS,
    Sample,
    SampleStore,
    SampleStoreError,
    SampleWriter,
    StoreSpec,
)
from envcomplex.data.sources import VideoSource, find_sources
from envcomplex.data.tracks import (
    DynamicsError,
    DynamicsTrack,
    EmptyDynamicsError,
    InfoTrack,
    read_track,
)
from envcomplex.detection import Detection, Detector, make_detector
from envcomplex.detection.classes import canonical_class
from envcomplex.heatmap import render_overlay
from envcomplex.io import atomic_write_bytes, atomic_write_json
from envcomplex.jobs import (
    Job,
    Skipped,
    file_sha256,
    settings_record,
    start_over,
    write_skipped,
)
from envcomplex.pipeline import DetectedSegment, detect_segments

log = logging.getLogger(__name__)

# reasons for which a video counts as failed (the others are what its input says)
FAILURES = frozenset({"unreadable video", "detector failure", "internal error"})
_SAVE_EVERY_S = 2.0  # skipped.csv is rewritten at most this often, and at the end [s]
STAGES = ("dynamics", "decode", "detect", "heatmaps")  # seconds spent in each


@dataclass(frozen=True)
class PrepareSettings:
    """What every video is processed with (the parts of the command a worker needs).

    Attributes:
        detector, detector_args: the backend and its ``K=V`` arguments.
        heatmap_size: ``(W, H)`` of the heat maps.
        rate_hz: dynamics samples per second.
        segment_s: the sample length; labelled rows of another length are skipped.
        n_keyframes: keyframes per segment.
        accel_sign: the info files' accelerometer convention (-1 for BDD100K's phones).
        require_dynamics: skip segments without dynamics instead of keeping them with
            dynamics source ``"none"``.
    """

    detector: str = "none"
    detector_args: tuple[tuple[str, str], ...] = ()
    heatmap_size: tuple[int, int] = (128, 72)
    rate_hz: float = 10.0
    segment_s: float = SEGMENT_S
    n_keyframes: int = N_KEYFRAMES
    accel_sign: float = -1.0
    require_dynamics: bool = False

    @property
    def spec(self) -> StoreSpec:
        w, h = self.heatmap_size
        n_dyn = int(round(self.segment_s * self.rate_hz))
        return StoreSpec((self.n_keyframes, h, w), (n_dyn, 4), self.rate_hz)

    def make_detector(self) -> Detector:
        return make_detector(self.detector, **dict(self.detector_args))

    def record(self, detector: Detector, labels_sha256: str) -> dict[str, Any]:
        """Everything that shapes a sample, as the store's manifest records it."""
        config = getattr(detector, "config", None)
        return settings_record(
            {
                **asdict(self),
                "detector_args": dict(self.detector_args),
                "detector_settings": getattr(detector, "description", self.detector),
                "classes": getattr(config, "classes", None),
                "labels_sha256": labels_sha256,
            }
        )


@dataclass
class VideoResult:
    """What processing one video gave: its samples, what was skipped and why, the times."""

    video: str
    samples: list[Sample] = field(default_factory=list)
    skipped: list[Skipped] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))
    preview_png: bytes | None = None

    def skip(self, row: SegmentLabel | None, reason: str, detail: str) -> None:
        """List ``row`` (None: the whole video) as left out, failed where the video broke."""
        part = "" if row is None else f"{row.start_s:g}-{row.end_s:g}"
        outcome = "failed" if reason in FAILURES else "skipped"
        self.skipped.append(Skipped(self.video, reason, detail, part, outcome))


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


def _reason(path: Path | None) -> str:
    """The skip reason for an unusable dynamics file."""
    return "bad dynamics" if path is not None and path.suffix.lower() == ".csv" else "bad info"


def _sample(
    video: VideoSource,
    row: SegmentLabel,
    settings: PrepareSettings,
    part: DetectedSegment,
    dyn: np.ndarray,
    source: str,
    note: str | None,
    track: DynamicsTrack | None,
) -> Sample:
    found = part.found or []
    classes = Counter(canonical_class(c) for d in found for c in d.categories)
    meta: dict[str, Any] = {
        "video": video.name,
        "split": video.split,
        "start_s": row.start_s,
        "end_s": row.end_s,
        "detector": settings.detector,
        "driving": int(row.driving),
        "n_boxes": [len(d) for d in found],
        "boxes": dict(sorted(classes.items())),
        "frame_indices": part.frames.frame_indices.tolist(),
        "image_size": list(part.frames.image_size),
        "dynamics_source": source,
    }
    if note:
        meta["dynamics_note"] = note
    if isinstance(track, InfoTrack) and source != NO_DYNAMICS:
        meta["vehicle_frame"] = track.frame.to_json()
    return Sample(heatmaps=part.heat, dynamics=dyn, label=int(row.complexity), group=video.name,
                  meta=meta)  # fmt: skip


def _labelled(rows: Sequence[SegmentLabel], settings: PrepareSettings, result: VideoResult):
    """The rows that can become samples; the others are listed in ``result``."""
    if not rows:
        result.skip(None, "unlabelled", "no rows in the labels file")
        return []
    todo = []
    for row in rows:
        if row.complexity is None:
            result.skip(row, "unlabelled", "complexity is empty")
        elif abs(row.end_s - row.start_s - settings.segment_s) > 1e-6:
            length = f"{row.end_s - row.start_s:g} s long, samples are {settings.segment_s:g} s"
            result.skip(row, "bad segment", length)
        else:
            todo.append(row)
    return todo


def _open_track(
    video: VideoSource, settings: PrepareSettings
) -> tuple[DynamicsTrack | None, str | None, bool]:
    """``(track or None, why there is none, usable)``: not usable skips the video."""
    path = video.dynamics_path
    if path is None:
        return None, "no info file or dynamics CSV", True
    try:
        return read_track(path, settings.accel_sign), None, True
    except EmptyDynamicsError as e:
        return None, str(e), True
    except DynamicsError as e:
        return None, str(e), False


def process_video(
    video: VideoSource,
    rows: Sequence[SegmentLabel],
    settings: PrepareSettings,
    detector: Detector,
    preview: bool = False,
) -> VideoResult:
    """Turn one video's labelled segments into samples; never raises for bad data.

    With ``preview``, ``result.preview_png`` shows the first sample (:func:`preview_strip`).
    """
    result = VideoResult(video.name)
    todo = _labelled(rows, settings, result)
    if not todo:
        return result
    tick = time.perf_counter()
    track, why_none, usable = _open_track(video, settings)
    result.seconds["dynamics"] += time.perf_counter() - tick
    if not usable or (track is None and settings.require_dynamics):
        reason = "no dynamics" if usable else _reason(video.dynamics_path)
        for row in todo:
            result.skip(row, reason, why_none or "")
        return result

    n_dyn = settings.spec.dynamics_shape[0]
    done: set[int] = set()
    try:
        reader = KeyframeReader(video.video_path, settings.n_keyframes)
        parts = detect_segments(
            reader,
            [(row.start_s, row.end_s) for row in todo],
            detector,
            settings.heatmap_size,
            video=video.name,
            seconds=result.seconds,
            pixels=preview,
        )
        for part in parts:
            done.add(part.frames.index)
            row = todo[part.frames.index]
            if part.error is not None:
                result.skip(row, "detector failure", part.error)
                continue
            tick = time.perf_counter()
            dyn, source, note = np.zeros((n_dyn, 4), np.float32), NO_DYNAMICS, why_none
            if track is not None:
                try:
                    dyn, source = (
                        track.window(row.start_s, row.end_s, settings.rate_hz),
                        track.source,
                    )
                except DynamicsError as e:
                    note = str(e)
            result.seconds["dynamics"] += time.perf_counter() - tick
            if source == NO_DYNAMICS and settings.require_dynamics:
                result.skip(row, "no dynamics", note or "")
                continue
            result.samples.append(_sample(video, row, settings, part, dyn, source, note, track))
            if preview and result.preview_png is None:
                strip = preview_strip(part.frames.frames, part.found, part.heat)
                ok, png = cv2.imencode(".png", strip)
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


def _init_worker(settings: PrepareSettings, threads: int) -> None:
    """A worker process: its share of the cores for OpenCV (DNN and colour conversion), so
    that the workers together do not ask for more threads than there are cores."""
    global _WORKER
    cv2.setNumThreads(threads)
    _WORKER = (settings, settings.make_detector())


def _run(task: tuple[VideoSource, list[SegmentLabel], bool]) -> VideoResult:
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
        description="Turn videos (a BDD100K root or any folder), their dynamics and complexity "
        "labels into a sample store.",
    )
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--bdd-root", type=Path, help="BDD100K root (videos/, info/)")
    where.add_argument(
        "--videos",
        type=Path,
        help="any folder of .mp4/.mov videos, searched recursively (dynamics from <stem>.json "
        "or <stem>.dynamics.csv beside each, where there is one)",
    )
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
        "darknet: cfg=, weights=, names=; labels: boxes_dir=, default ROOT/boxes)",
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
        "--require-dynamics",
        action="store_true",
        help="skip segments without dynamics (default: keep them, dynamics source 'none', "
        "and train them with the fallback)",
    )
    p.add_argument(
        "--previews",
        type=int,
        default=5,
        help="write STORE/previews/<video>.png (keyframes, boxes, heat) for this many videos",
    )
    p.add_argument(
        "--fresh",
        action="store_true",
        help="delete the store --out holds and make it again (without it, a rerun resumes it, "
        "and other settings are refused)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _dataset_source(root: Path) -> str:
    """``"simulator"`` for a dataset of ``envcomplex.sim.make_dataset``, else ``"video"``."""
    try:
        config = json.loads((root / "dataset.json").read_text())["config"]
        return "simulator" if "envs" in config else "video"
    except (OSError, ValueError, KeyError, TypeError):
        return "video"


def _setup(args: argparse.Namespace) -> tuple[PrepareSettings, Detector, list, list, str]:
    """Settings, detector, videos, labels and the labels' hash; bad input: a UsageError."""
    root = args.bdd_root or args.videos
    option = "--bdd-root" if args.bdd_root else "--videos"
    try:
        detector_args = parse_detector_args(args.detector_arg)
        if args.detector == "labels" and "boxes_dir" not in dict(detector_args):
            detector_args += (("boxes_dir", str(root / "boxes")),)
        settings = PrepareSettings(
            args.detector,
            detector_args,
            rate_hz=args.rate_hz,
            accel_sign=args.accel_sign,
            require_dynamics=args.require_dynamics,
        )
        detector = settings.make_detector()  # bad arguments fail here, before any work
        everything = find_sources(bdd_root=args.bdd_root, videos=args.videos)
        labels = read_labels(args.labels, {v.name for v in everything})  # any split's names
        labels_sha = file_sha256(args.labels)
    except (ValueError, TypeError) as e:
        raise UsageError(str(e)) from None
    videos = [v for v in everything if args.split is None or v.split in args.split]
    if not videos:
        raise UsageError(f"{option} {root}: no videos" + (" of that --split" if args.split else ""))
    return settings, detector, videos, labels, labels_sha


def _open_store(
    args, argv: list[str] | None, settings: PrepareSettings, record: dict[str, Any]
) -> tuple[Job, SampleWriter]:
    """The job and the store it writes, its settings checked against a store it resumes
    (a store made before ``job.json``: against the settings its manifest holds)."""
    root = args.bdd_root or args.videos
    if args.fresh:  # start over: the store made before goes
        start_over(args.out, "manifest.json")
    try:
        old = SampleStore(args.out).attrs if (args.out / "manifest.json").is_file() else None
        if old is None:  # a new store (or a folder that is not one: refused here)
            writer = SampleWriter(args.out, settings.spec)
        else:
            _upgrade_skipped(args.out / Job.SKIPPED)
        job = Job(
            args.out, "envcomplex.prepare", record,
            recorded=None if old is None else old.get("settings", {}),
        )  # fmt: skip
        if old is not None:
            writer = SampleWriter(args.out, settings.spec)
    except SampleStoreError as e:
        raise UsageError(str(e)) from None
    writer.set_attrs(
        settings=record,
        detector=settings.detector,
        detector_args=dict(settings.detector_args),
        layout="bdd" if args.bdd_root else "folder",
        root=str(root.resolve()),
        source=_dataset_source(root),
        labels=str(args.labels.resolve()),
        labels_sha256=record["labels_sha256"],
        command=shlex.join([sys.executable, "-m", "envcomplex.prepare", *(argv or sys.argv[1:])]),
    )
    return job, writer


def _upgrade_skipped(path: Path) -> None:
    """Rewrite a ``skipped.csv`` of a store made before ``job.json`` (``video, start_s,
    end_s, reason, detail``) in the format jobs share, so that its rows survive a resume."""
    if not path.is_file():
        return
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames != ["video", "start_s", "end_s", "reason", "detail"]:
            return
        rows = [
            Skipped(
                r["video"], r["reason"], r["detail"],
                f"{r['start_s']}-{r['end_s']}" if r["start_s"] else "",
                "failed" if r["reason"] in FAILURES else "skipped",
            )
            for r in reader
        ]  # fmt: skip
    write_skipped(path, rows)


def _tasks(args, job: Job, writer: SampleWriter, videos: list, labels: list) -> list[tuple]:
    """The videos still to do, with their rows; previews for those likeliest to give one."""
    rows_of: dict[str, list[SegmentLabel]] = {}
    for row in labels:
        rows_of.setdefault(row.video, []).append(row)
    pending = job.plan(videos, key=lambda v: v.name, done=lambda v: writer.has_shard(v.name))
    labelled = [
        v for v in pending if any(r.complexity is not None for r in rows_of.get(v.name, []))
    ]
    labelled.sort(key=lambda v: v.dynamics_path is None)  # stable: those with dynamics first
    hopeful = {v.name for v in labelled[: max(args.previews, 0)]}  # likeliest to give samples
    return [(v, rows_of.get(v.name, []), v.name in hopeful) for v in pending]


def _results(args, settings: PrepareSettings, detector: Detector, tasks: list) -> Iterator:
    """Each task's :class:`VideoResult`, in this process or in ``--workers`` processes."""
    if args.workers == 1 or len(tasks) <= 1:
        global _WORKER
        _WORKER = (settings, detector)
        yield from map(_run, tasks)
        return
    context = multiprocessing.get_context("spawn")
    threads = max(1, (os.cpu_count() or 1) // args.workers)
    pool = context.Pool(args.workers, initializer=_init_worker, initargs=(settings, threads))
    try:
        yield from pool.imap(_run, tasks, chunksize=1)
    finally:
        pool.terminate()
        pool.join()


def _main(argv: list[str] | None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    settings, detector, videos, labels, labels_sha = _setup(args)
    job, writer = _open_store(args, argv, settings, settings.record(detector, labels_sha))
    tasks = _tasks(args, job, writer, videos, labels)
    seconds = dict.fromkeys(STAGES, 0.0)
    written = 0
    start = last_saved = time.perf_counter()
    bar = job.progress(len(tasks), "prepare", "video", args.no_progress)
    try:
        with contextlib.closing(_results(args, settings, detector, tasks)) as results:
            for result in results:
                if result.samples:
                    written += writer.write_shard(result.video, result.samples)
                if result.preview_png is not None:
                    atomic_write_bytes(
                        args.out / "previews" / f"{result.video}.png", result.preview_png
                    )
                job.add(result.skipped, save=False)
                if time.perf_counter() - last_saved >= _SAVE_EVERY_S:
                    job.save()
                    last_saved = time.perf_counter()
                for stage, value in result.seconds.items():
                    seconds[stage] += value
                bar.update(1)
                bar.set_postfix(samples=written, skipped=len(job.rows))
    finally:
        bar.close()
        job.save()  # also when interrupted: nothing is lost
    store = SampleStore(args.out)
    summary = {
        "videos": len(videos),
        "videos_processed": len(tasks),
        "videos_resumed": len(videos) - len(tasks),
        "samples_written": written,
        "samples_in_store": len(store),
        "dynamics_sources": store.dynamics_counts(),
        "skipped": job.counts(),
        "videos_failed": sorted({row.item for row in job.failed()}),
        "seconds": {**seconds, "wall": time.perf_counter() - start},
        "workers": args.workers,
    }
    atomic_write_json(args.out / "prepare.json", summary)
    shown = ", ".join(f"{k}: {n}" for k, n in job.counts().items()) or "none"
    print(
        f"{written} samples from {len(tasks)} videos ({len(videos) - len(tasks)} already done); "
        f"{len(store)} in the store; skipped {shown}"
    )
    if len(store):
        print(store.describe_dynamics())
    print(f"wrote {args.out} (skipped.csv lists what did not become a sample)")
    return job.finish() if len(store) else 1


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
