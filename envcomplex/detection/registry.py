"""``make_detector(name, **kwargs)``: every detector backend by name.

This package registers its own backends here (``none``, ``darknet``, ``yolov3-tiny``,
``labels``); the simulator's (``oracle``, ``yolo``) register themselves from
:mod:`envcomplex.sim.detectors`, which ``import envcomplex.sim`` loads, so registration
flows up the layers and this module imports nothing above it. A factory imports its backend
when called, so that ``make_detector("none")`` imports neither OpenCV's DNN module nor torch.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from envcomplex.detection.base import Detector, NoneDetector


def _darknet(**kwargs: Any) -> Detector:
    from envcomplex.detection.darknet import DarknetDetector

    return DarknetDetector(**kwargs)


def _yolov3_tiny(**kwargs: Any) -> Detector:
    from envcomplex.detection.darknet import yolov3_tiny

    return yolov3_tiny(**kwargs)


def _labels(**kwargs: Any) -> Detector:
    from envcomplex.detection.labels import LabelsDetector

    return LabelsDetector(**kwargs)


_REGISTRY: dict[str, Callable[..., Detector]] = {
    "none": NoneDetector,
    "darknet": _darknet,
    "yolov3-tiny": _yolov3_tiny,
    "labels": _labels,
}


def register_detector(name: str, factory: Callable[..., Detector]) -> None:
    """Make ``factory(**kwargs)`` available as ``make_detector(name, **kwargs)``.

    Raises:
        ValueError: ``name`` is not a non-empty str.
        TypeError: ``factory`` is not callable (a ``"module:attribute"`` string is not
            taken: it would hide an import from the layers' checks).
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"detector name must be a non-empty str, got {name!r}")
    if not callable(factory):
        raise TypeError(f"detector factory must be callable, got {factory!r}")
    _REGISTRY[name] = factory


def available_detectors() -> list[str]:
    """The registered backend names, sorted."""
    return sorted(_REGISTRY)


def make_detector(name: str, **kwargs: Any) -> Detector:
    """Build the detector registered as ``name`` with ``kwargs``.

    Raises:
        ValueError: no detector of that name (the message lists the known ones).

    Example:
        >>> import numpy as np
        >>> det = make_detector("none")
        >>> len(det.detect([np.zeros((360, 640, 3), np.uint8)])[0])
        0
    """
    if name not in _REGISTRY:
        raise ValueError(
            f"unknown detector {name!r}; available: {', '.join(available_detectors())}"
        )
    return _REGISTRY[name](**kwargs)


__all__ = ["available_detectors", "make_detector", "register_detector"]
