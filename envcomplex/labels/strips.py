"""Keyframe strips of segments: one small JPEG each, rendered ahead on a bounded pool.

A strip is the 12 keyframes of one segment (:func:`envcomplex.data.keyframes.keyframe_indices`)
side by side in a 6 x 2 grid, each :data:`STRIP_WIDTH_PX` wide, cached on disk under
``LABELS_DIR/cache/strips``. Rendering seeks to the segment's first keyframe and decodes
only its 4 s, so a strip costs the same in a 40 s video as in a 4 s one. :class:`StripCache`
renders on ``workers`` threads (OpenCV's decoder releases the GIL) from a priority queue:
what a page asks for now first, the segments a volunteer will see next behind it. Nothing
waits for a render: :meth:`StripCache.get` answers at once with the strip, or with None
while it is being made, so the page asks again and its other requests never queue behind a
decode.
"""

from __future__ import annotations

import hashlib
import heapq
import itertools
import logging
import threading
from pathlib import Path

import numpy as np

from envcomplex.data.keyframes import N_KEYFRAMES, VideoError, keyframe_indices
from envcomplex.io import atomic_write_bytes
from envcomplex.labels.segments import Segment

log = logging.getLogger(__name__)
STRIP_WIDTH_PX = 160  # width of one keyframe in the strip
STRIP_COLUMNS = 6
URGENT, AHEAD = 0, 1  # priorities: a page waits for it; a volunteer will see it soon


def render_strip(segment: Segment, width: int = STRIP_WIDTH_PX) -> bytes:
    """The JPEG strip of ``segment``: its keyframes in a grid of :data:`STRIP_COLUMNS`.

    Raises:
        VideoError: the video cannot be opened, or ends before the segment's keyframes.
    """
    import cv2

    cap = cv2.VideoCapture(str(segment.video_path), cv2.CAP_FFMPEG)
    try:
        if not cap.isOpened():
            raise VideoError(f"{segment.video_path}: OpenCV cannot open it")
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        if not 0 < fps < 1000:
            raise VideoError(f"{segment.video_path}: frame rate {fps!r} is not usable")
        wanted = keyframe_indices(segment.start_s, segment.end_s, fps, N_KEYFRAMES)
        cap.set(cv2.CAP_PROP_POS_FRAMES, float(wanted[0]))
        position, last, image, tiles = int(wanted[0]), None, None, []
        for frame in (int(i) for i in wanted):
            if frame != last:  # two keyframes of a short segment may be one frame
                while position < frame:
                    if not cap.grab():
                        raise VideoError(f"{segment.video_path}: ends before {segment.end_s:g} s")
                    position += 1
                ok, image = cap.read()
                if not ok or image is None:
                    raise VideoError(f"{segment.video_path}: ends before {segment.end_s:g} s")
                position, last = position + 1, frame
            height = max(1, round(image.shape[0] * width / image.shape[1]))
            tiles.append(cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA))
    finally:
        cap.release()
    rows = [np.concatenate(tiles[k : k + STRIP_COLUMNS], axis=1)
            for k in range(0, len(tiles), STRIP_COLUMNS)]  # fmt: skip
    ok, jpeg = cv2.imencode(".jpg", np.concatenate(rows, axis=0), [cv2.IMWRITE_JPEG_QUALITY, 80])
    if not ok:
        raise VideoError(f"{segment.video_path}: the strip could not be encoded")
    return jpeg.tobytes()


class StripCache:
    """Strips on disk, rendered by ``workers`` threads in priority order."""

    def __init__(self, folder: str | Path, workers: int = 2) -> None:
        if workers < 1:
            raise ValueError(f"strip workers must be >= 1, got {workers}")
        self.folder = Path(folder)
        self._queue: list[tuple[int, int, str, Segment]] = []
        self._queued: dict[str, int] = {}  # segment id -> its best priority queued
        self._failed: dict[str, str] = {}
        self._ready = threading.Condition()
        self._order = itertools.count()
        self._threads = [
            threading.Thread(target=self._work, name=f"strips-{k}", daemon=True)
            for k in range(workers)
        ]
        for thread in self._threads:
            thread.start()

    def path(self, segment: Segment) -> Path:
        key = f"{segment.video_path.resolve()}@{segment.start_s:g}-{segment.end_s:g}"
        return self.folder / f"{hashlib.sha1(key.encode()).hexdigest()[:20]}.jpg"

    def render(self, segment: Segment) -> bytes:
        """Render ``segment``'s strip now (the workers call this)."""
        return render_strip(segment)

    def get(self, segment: Segment) -> bytes | str | None:
        """The strip's JPEG bytes; a str saying why it cannot be made; or None while it is
        being made (it is then queued first)."""
        path = self.path(segment)
        if path.is_file():
            return path.read_bytes()
        if segment.id in self._failed:
            return self._failed[segment.id]
        self.request([segment], URGENT)
        return None

    def request(self, segments: list[Segment], priority: int = AHEAD) -> None:
        """Queue ``segments`` not yet on disk (a segment queued twice keeps its best place)."""
        with self._ready:
            for segment in segments:
                sid = segment.id
                if sid in self._failed or self._queued.get(sid, 99) <= priority:
                    continue
                if self.path(segment).is_file():
                    continue
                self._queued[sid] = priority
                heapq.heappush(self._queue, (priority, next(self._order), sid, segment))
            self._ready.notify_all()

    def _work(self) -> None:
        while True:
            with self._ready:
                while not self._queue:
                    self._ready.wait()
                priority, _, sid, segment = heapq.heappop(self._queue)
                if self._queued.get(sid) != priority:  # a better place was taken meanwhile
                    continue
            try:
                if not self.path(segment).is_file():
                    atomic_write_bytes(self.path(segment), self.render(segment))
            except VideoError as e:
                self._failed[sid] = str(e)
            except Exception as e:  # a bug: logged, and the page is told
                log.exception("strip of %s failed", sid)
                self._failed[sid] = f"{type(e).__name__}: {e}"
            finally:
                with self._ready:
                    if self._queued.get(sid) == priority:
                        del self._queued[sid]

    def pending(self) -> int:
        """Strips queued and not yet rendered."""
        with self._ready:
            return len(self._queued)


__all__ = ["AHEAD", "STRIP_COLUMNS", "STRIP_WIDTH_PX", "URGENT", "StripCache", "render_strip"]
