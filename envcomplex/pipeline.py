"""From a video to heat maps, segment by segment: what ``prepare`` and ``predict`` share.

:func:`detect_segments` decodes each segment's keyframes (:class:`KeyframeReader`, one pass
over the video) in a thread a few segments ahead, detects each keyframe once (a keyframe
that two overlapping segments share is detected once), and makes the segment's heat maps
(Algorithm 1, :func:`envcomplex.heatmap.heat_maps`). OpenCV's decoder and DNN release the
GIL, so decoding the next segment overlaps detecting this one. A detector that fails on a
segment does not end the pass: that segment comes out with its ``error`` and no heat maps.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from envcomplex.data.keyframes import KeyframeReader, SegmentFrames
from envcomplex.detection import Detection, Detector
from envcomplex.detection.labels import IndexedDetector
from envcomplex.heatmap import heat_maps


@dataclass(frozen=True)
class DetectedSegment:
    """One segment's keyframes, their boxes and heat maps (None where ``error`` says why)."""

    frames: SegmentFrames
    found: list[Detection] | None
    heat: np.ndarray | None
    error: str | None = None


def prefetch(items: Iterator[Any], timer: dict[str, float], depth: int = 2) -> Iterator[Any]:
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


def _timed(items: Iterator[Any], timer: dict[str, float]) -> Iterator[Any]:
    while True:
        tick = time.perf_counter()
        item = next(items, None)
        timer["decode"] += time.perf_counter() - tick
        if item is None:
            return
        yield item


def _blank(seg: SegmentFrames) -> list[np.ndarray]:
    """Read-only black frames of the right size, for detectors that ignore pixels."""
    w, h = seg.image_size
    return [np.broadcast_to(np.zeros(1, np.uint8), (h, w, 3))] * len(seg.frame_indices)


def detect_segments(
    reader: KeyframeReader,
    windows: Sequence[tuple[float, float]],
    detector: Detector,
    heat_size: tuple[int, int],
    *,
    video: str,
    seconds: dict[str, float],
    pixels: bool = False,
    keyframes: dict[int, Detection] | None = None,
    prefetch_ahead: bool = True,
) -> Iterator[DetectedSegment]:
    """Each segment of ``windows`` that the video holds, as its last keyframe is decoded.

    Args:
        reader: the video's reader (``reader.frames_read`` says, afterwards, how far it got).
        windows: ``(start_s, end_s)`` of each segment.
        detector: looks at pixels, or reads boxes by frame index (``labels``).
        heat_size: ``(W, H)`` of the heat maps.
        video: the name a ``labels`` detector looks the video's boxes up by.
        seconds: ``decode``, ``detect`` and ``heatmaps`` are added to.
        pixels: keep the keyframes' images even for a detector that needs none (previews).
        keyframes: frame index -> boxes, shared across calls (each keyframe detected once).
        prefetch_ahead: decode in a thread ahead of detection.

    Raises:
        VideoError: the video cannot be opened or not a frame decoded.
    """
    by_index = isinstance(detector, IndexedDetector)
    need_pixels = pixels or (getattr(detector, "needs_pixels", True) and not by_index)
    cache = {} if keyframes is None else keyframes
    segments: Iterable[SegmentFrames] = reader.segments(windows, pixels=need_pixels)
    runner = prefetch if prefetch_ahead else _timed
    for seg in runner(iter(segments), seconds):
        tick = time.perf_counter()
        try:
            todo = sorted({int(i) for i in seg.frame_indices} - set(cache))
            if todo and by_index:
                new = detector.detect_at(video, todo)
            elif todo:
                frame_of = dict(zip((int(i) for i in seg.frame_indices), seg.frames or _blank(seg)))
                new = detector.detect([frame_of[i] for i in todo])
            else:
                new = []
            if len(new) != len(todo):
                raise ValueError(f"{len(new)} detections for {len(todo)} frames")
        except Exception as e:  # any backend, any failure: this segment's, the pass goes on
            seconds["detect"] += time.perf_counter() - tick
            yield DetectedSegment(seg, None, None, f"{type(e).__name__}: {e}")
            continue
        cache.update(zip(todo, new))
        found = [cache[int(i)] for i in seg.frame_indices]
        seconds["detect"] += time.perf_counter() - tick
        tick = time.perf_counter()
        heat = heat_maps(
            [d.boxes for d in found], [d.categories for d in found], seg.image_size, heat_size
        )
        seconds["heatmaps"] += time.perf_counter() - tick
        yield DetectedSegment(seg, found, heat)


__all__ = ["DetectedSegment", "detect_segments", "prefetch"]
