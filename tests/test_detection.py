"""Tests of envcomplex.detection: the Detection type and the backend registry."""

from __future__ import annotations

import subprocess
import sys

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


def test_registering_a_backend_takes_a_factory_not_a_module_path() -> None:
    register_detector("test-none", NoneDetector)
    assert "test-none" in available_detectors()
    assert isinstance(make_detector("test-none"), NoneDetector)
    with pytest.raises(ValueError, match="non-empty str"):
        register_detector("", NoneDetector)
    with pytest.raises(TypeError, match="must be callable, got 'envcomplex.detection.base:"):
        register_detector("test-path", "envcomplex.detection.base:NoneDetector")


def _imported_after(code: str) -> set[str]:
    """The modules a fresh interpreter holds after running ``code``."""
    probe = f"import sys\n{code}\nprint(' '.join(sorted(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return set(done.stdout.split())


def test_a_detector_imports_only_its_own_backend() -> None:
    """``none`` needs neither torch nor OpenCV's DNN backend (darknet); the simulator's
    detectors register on ``import envcomplex.sim`` and still import no torch."""
    held = _imported_after("from envcomplex.detection import make_detector; make_detector('none')")
    assert "torch" not in held and "envcomplex.detection.darknet" not in held
    held = _imported_after(
        "import envcomplex.sim\n"
        "from envcomplex.detection import available_detectors, make_detector\n"
        "assert {'oracle', 'yolo'} <= set(available_detectors())\n"
        "make_detector('oracle')"
    )
    assert "torch" not in held and "envcomplex.sim.detectors.yolo" not in held


def test_the_unknown_name_error_lists_the_simulators_detectors_once_registered() -> None:
    import envcomplex.sim  # noqa: F401

    with pytest.raises(ValueError, match=r"available: darknet, labels, none, oracle, .*yolo"):
        make_detector("yolov9")
