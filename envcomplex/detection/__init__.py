"""Object detectors behind one protocol, and the registry that builds them by name."""

from envcomplex.detection.base import Detection, Detector, NoneDetector, SceneDetector
from envcomplex.detection.registry import available_detectors, make_detector, register_detector

__all__ = [
    "Detection",
    "Detector",
    "NoneDetector",
    "SceneDetector",
    "available_detectors",
    "make_detector",
    "register_detector",
]
