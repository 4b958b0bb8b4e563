"""Tests of the labels backend: ground-truth boxes read from per-video JSON files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from envcomplex.detection import make_detector
from envcomplex.detection.labels import BoxFileError, IndexedDetector, read_box_file


def _box(category: str, x1: float, y1: float, x2: float, y2: float, **extra) -> dict:
    return {"category": category, "box2d": {"x1": x1, "y1": y1, "x2": x2, "y2": y2}, **extra}


def _write(folder: Path, video: str, frames, name: str | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{video}.json"
    path.write_text(json.dumps({"name": name or video, "frames": frames}))
    return path


def test_boxes_by_frame_index(tmp_path: Path) -> None:
    _write(
        tmp_path,
        "v1",
        [
            {
                "index": 5,
                "labels": [_box("car", 1, 2, 30, 40), _box("person", 5, 5, 9, 20, score=0.5)],
            },
            {"index": 15, "labels": [{"category": "lane", "poly2d": []}]},
            {"index": 25},
        ],
    )
    det = make_detector("labels", boxes_dir=str(tmp_path))
    assert isinstance(det, IndexedDetector) and det.needs_pixels is False
    a, b, c = det.detect_at("v1", [5, 15, 25])
    assert a.categories == ["car", "person"] and a.scores.tolist() == [1.0, 0.5]
    np.testing.assert_array_equal(a.boxes, [[1, 2, 30, 40], [5, 5, 9, 20]])
    assert len(b) == 0 and len(c) == 0  # a lane has no box2d; a frame without labels
    with pytest.raises(TypeError, match="call detect_at"):
        det.detect([np.zeros((4, 4, 3), np.uint8)])


def test_missing_frames_error_or_empty(tmp_path: Path) -> None:
    _write(tmp_path, "v1", [{"index": 5, "labels": [_box("car", 1, 2, 3, 4)]}])
    with pytest.raises(BoxFileError, match=r"v1.json: no entry for frame 6"):
        make_detector("labels", boxes_dir=tmp_path).detect_at("v1", [5, 6])
    found = make_detector("labels", boxes_dir=tmp_path, missing="empty").detect_at("v1", [5, 6])
    assert [len(d) for d in found] == [1, 0]
    with pytest.raises(BoxFileError, match="v2.json: no box file"):
        make_detector("labels", boxes_dir=tmp_path).detect_at("v2", [0])


@pytest.mark.parametrize(
    ("frames", "message"),
    [
        ([{"index": -1}], r"frames\[0\]\.index: expected an int >= 0"),
        ([{"index": 1}, {"index": 1}], r"frames\[1\]\.index: frame 1 is listed twice"),
        ([{"index": 1, "labels": [_box("car", 5, 0, 1, 4)]}], r"labels\[0\]\.box2d: needs finite"),
        (
            [{"index": 1, "labels": [{"category": "car", "box2d": {"x1": 1}}]}],
            r"box2d: expected numbers",
        ),
        ([{"index": 1, "labels": [_box("", 0, 0, 1, 1)]}], r"labels\[0\]\.category"),
        (
            [{"index": 1, "labels": [_box("car", 0, 0, 1, 1, score=3)]}],
            r"\.score: expected a number",
        ),
    ],
)
def test_malformed_box_files(tmp_path: Path, frames, message) -> None:
    path = _write(tmp_path, "v1", frames)
    with pytest.raises(BoxFileError, match=message):
        read_box_file(path, "v1")


def test_wrong_name_and_bad_folder(tmp_path: Path) -> None:
    path = _write(tmp_path, "v1", [], name="other")
    with pytest.raises(BoxFileError, match="field 'name' is 'other', expected 'v1'"):
        read_box_file(path, "v1")
    with pytest.raises(ValueError, match="no such folder"):
        make_detector("labels", boxes_dir=tmp_path / "absent")
