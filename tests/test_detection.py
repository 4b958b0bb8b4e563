"""Tests of envcomplex.detection: the Detection type and the backend registry."""

from __future__ import annotations

import numpy as np
import pytest

from envcomplex.detection import (
    Detection,
    Detector,
    NoneDetector,
    available_detectors,
    make_detector,
    register_detector,
)


def test_detection_normalises_types() -> None:
    d = Detection([[1, 2, 3, 4]], ("car",))
    assert d.boxes.dtype == np.float32 and d.boxes.shape == (1, 4)
    assert d.categories == ["car"] and d.scores.tolist() == [1.0]
    assert len(Detection.empty()) == 0 and Detection.empty().boxes.shape == (0, 4)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"boxes": [[1, 2, 3]], "categories": ["car"]}, r"shape \(N, 4\)"),
        ({"boxes": [[1, 2, 3, 4]], "categories": []}, "1 boxes but 0 categories"),
        ({"boxes": [[1, 2, 3, 4]], "categories": ["a"], "scores": [1, 2]}, "2 scores"),
    ],
)
def test_detection_rejects_inconsistent_fields(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        Detection(**kwargs)


def test_none_backend_detects_nothing_per_frame() -> None:
    det = make_detector("none")
    assert isinstance(det, Detector) and det.needs_pixels is False
    frames = [np.zeros((36, 64, 3), np.uint8)] * 3
    assert [len(d) for d in det.detect(frames)] == [0, 0, 0]


def test_unknown_backend_lists_the_known_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown detector 'yolov9'; available: .*none"):
        make_detector("yolov9")


def test_registering_a_backend_by_factory_and_by_path() -> None:
    register_detector("test-none", NoneDetector)
    register_detector("test-path", "envcomplex.detection.base:NoneDetector")
    assert {"test-none", "test-path"} <= set(available_detectors())
    assert isinstance(make_detector("test-path"), NoneDetector)
    with pytest.raises(ValueError, match="non-empty str"):
        register_detector("", NoneDetector)
