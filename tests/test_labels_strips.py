"""Tests of envcomplex.labels.strips: a segment's strip by seeking, rendered in priority order."""

from __future__ import annotations

import threading
import time

import cv2
import numpy as np
import pytest

from envcomplex.data.keyframes import KeyframeReader
from envcomplex.labels.segments import Catalogue, Segment
from envcomplex.labels.strips import AHEAD, URGENT, StripCache, render_strip


def test_seeking_gives_the_one_pass_readers_keyframes(real_dashcam_dir) -> None:
    for segment in Catalogue.from_root(real_dashcam_dir).segments:
        strip = cv2.imdecode(np.frombuffer(render_strip(segment), np.uint8), cv2.IMREAD_COLOR)
        assert strip.shape == (180, 960, 3)
        reader = KeyframeReader(segment.video_path)
        frames = next(iter(reader.segments([(segment.start_s, segment.end_s)]))).frames
        for k, frame in enumerate(frames):
            row, col = divmod(k, 6)
            tile = strip[row * 90 : (row + 1) * 90, col * 160 : (col + 1) * 160].astype(float)
            want = cv2.resize(frame, (160, 90), interpolation=cv2.INTER_AREA).astype(float)
            assert np.abs(tile - want).mean() < 4.0, (segment.id, k)  # JPEG noise only


class _Recording(StripCache):
    """Renders in order, one at a time, once released; remembers the order."""

    def __init__(self, folder) -> None:
        self.order, self.gate = [], threading.Event()
        super().__init__(folder, workers=1)

    def render(self, segment):
        self.gate.wait(10)
        self.order.append(segment.id)
        return b"jpeg"


def _segment(tmp_path, k: int) -> Segment:
    return Segment(f"v{k}", 0.0, 4.0, tmp_path / f"v{k}.mp4", None)


def test_what_a_page_waits_for_comes_before_what_is_ahead(tmp_path) -> None:
    cache = _Recording(tmp_path / "strips")
    ahead = [_segment(tmp_path, k) for k in range(4)]
    cache.request(ahead, AHEAD)
    time.sleep(0.1)  # the worker has taken v0 and waits at the gate
    assert cache.get(ahead[3]) is None  # not there yet: queued first
    cache.request(ahead, AHEAD)  # asked again: no second render, v3 keeps its place
    cache.gate.set()
    for _ in range(100):
        if cache.pending() == 0:
            break
        time.sleep(0.02)
    assert cache.order == ["v0@0", "v3@0", "v1@0", "v2@0"]
    assert cache.get(ahead[3]) == b"jpeg" and URGENT < AHEAD


def test_a_video_that_cannot_be_read_says_why(tmp_path) -> None:
    (tmp_path / "v0.mp4").write_text("not a video")
    cache = StripCache(tmp_path / "strips", workers=1)
    segment = _segment(tmp_path, 0)
    assert cache.get(segment) is None
    for _ in range(100):
        found = cache.get(segment)
        if isinstance(found, str):
            break
        time.sleep(0.02)
    assert isinstance(found, str) and "v0.mp4" in found
    with pytest.raises(ValueError, match="workers must be >= 1"):
        StripCache(tmp_path, workers=0)
