"""Tests of envcomplex.data.keyframes on short videos written by the tests."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from envcomplex.data import keyframes as kf
from envcomplex.data.keyframes import (
    KeyframeReader,
    VideoError,
    keyframe_indices,
    keyframe_times,
    probe_video,
)
from envcomplex.data.synthetic import frame_index_of, tag_rotation, write_video


@pytest.fixture(scope="module")
def video(tmp_path_factory) -> Path:
    """9 s at 30 fps, 128x72: two whole 4 s segments and one second left over."""
    return write_video(tmp_path_factory.mktemp("kf") / "clip.mov", 9.0, 30.0, (128, 72))


def test_keyframe_times_are_centres_of_equal_parts() -> None:
    np.testing.assert_allclose(keyframe_times(0, 4, 4), [0.5, 1.5, 2.5, 3.5])
    assert keyframe_indices(4, 8, 30.0).tolist() == list(range(125, 240, 10))
    assert keyframe_indices(0, 4, 29.97)[-1] == 114
    with pytest.raises(ValueError, match="fps must be positive"):
        keyframe_indices(0, 4, 0.0)


def test_probe_reads_the_header(video: Path) -> None:
    probe = probe_video(video)
    assert (probe.width, probe.height, probe.n_frames) == (128, 72, 270)
    assert probe.fps == pytest.approx(30.0) and probe.duration_s == pytest.approx(9.0)


def test_segments_hold_the_right_frames_and_short_clips_give_fewer(video: Path) -> None:
    reader = KeyframeReader(video)
    got = list(reader.segments([(0.0, 4.0), (4.0, 8.0), (8.0, 12.0)]))
    assert [s.index for s in got] == [0, 1]  # the video ends at 9 s, before 8..12 s
    assert reader.frames_read == 270 and reader.seconds_read == pytest.approx(9.0)
    for seg in got:
        assert seg.image_size == (128, 72) and len(seg.frames) == 12
        assert seg.frames[0].shape == (72, 128, 3) and seg.frames[0].dtype == np.uint8
        assert [frame_index_of(f) for f in seg.frames] == seg.frame_indices.tolist()
    assert got[1].frame_indices.tolist() == list(range(125, 240, 10))


def test_overlapping_and_unordered_windows(video: Path) -> None:
    got = {s.index: s for s in KeyframeReader(video).segments([(4.0, 8.0), (2.0, 6.0)])}
    assert sorted(got) == [0, 1]
    assert [frame_index_of(f) for f in got[1].frames] == got[1].frame_indices.tolist()


class _Counting:
    """A VideoCapture that counts grab() and retrieve() calls."""

    def __init__(self, cap, counts) -> None:
        self.cap, self.counts = cap, counts

    def grab(self):
        self.counts["grab"] += 1
        return self.cap.grab()

    def retrieve(self):
        self.counts["retrieve"] += 1
        return self.cap.retrieve()

    def release(self):
        self.cap.release()


def test_one_pass_retrieves_only_keyframes_and_stops_after_the_last(video, monkeypatch) -> None:
    counts = {"open": 0, "grab": 0, "retrieve": 0}
    real_open = kf._open

    def counting_open(path):
        counts["open"] += 1
        return _Counting(real_open(path), counts)

    reader = KeyframeReader(video)
    monkeypatch.setattr(kf, "_open", counting_open)
    segs = list(reader.segments([(0.0, 4.0), (4.0, 8.0)]))
    assert len(segs) == 2 and counts["open"] == 1
    assert counts["grab"] == 236  # frames 0..235: the last keyframe is frame 235
    assert counts["retrieve"] == 1 + 24  # the first frame (for its size) and the keyframes
    counts.update(grab=0, retrieve=0)
    segs = list(reader.segments([(0.0, 4.0), (4.0, 8.0)], pixels=False))
    assert counts["retrieve"] == 1 and segs[0].frames is None and segs[0].image_size == (128, 72)


@pytest.mark.parametrize("size", [(72, 128), (130, 74)])
def test_portrait_and_odd_sized_videos(tmp_path: Path, size) -> None:
    path = write_video(tmp_path / "odd.mov", 4.5, 30.0, size)
    (seg,) = KeyframeReader(path).segments([(0.0, 4.0)])
    assert seg.image_size == size and seg.frames[3].shape == (size[1], size[0], 3)
    assert [frame_index_of(f) for f in seg.frames] == seg.frame_indices.tolist()


def test_rotated_video_comes_out_upright(tmp_path: Path) -> None:
    path = tag_rotation(write_video(tmp_path / "rot.mov", 4.5, 30.0, (128, 72)), 90)
    (seg,) = KeyframeReader(path).segments([(0.0, 4.0)])
    assert seg.image_size == (72, 128) and seg.frames[0].shape == (128, 72, 3)
    turned_back = [cv2.rotate(f, cv2.ROTATE_90_COUNTERCLOCKWISE) for f in seg.frames]
    assert [frame_index_of(f) for f in turned_back] == seg.frame_indices.tolist()


def test_truncated_and_missing_videos_are_errors(tmp_path: Path, video: Path) -> None:
    cut = tmp_path / "cut.mov"
    cut.write_bytes(video.read_bytes()[: video.stat().st_size // 2])
    with pytest.raises(VideoError, match="cut.mov: OpenCV cannot open it"):
        KeyframeReader(cut)
    with pytest.raises(VideoError, match="no such video file"):
        probe_video(tmp_path / "absent.mov")
    junk = tmp_path / "junk.mov"
    junk.write_bytes(b"\x00" * 4096)
    with pytest.raises(VideoError, match="junk.mov"):
        KeyframeReader(junk)
