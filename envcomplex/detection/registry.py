"""``make_detector(name, **kwargs)``: one place that knows every detector backend.

Backends are registered by name, either as a factory or as a ``"module:attribute"`` string
that is imported on first use, so that ``make_detector("darknet")`` does not import OpenCV's
DNN module, nor ``make_detector("none")`` torch.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from envcomplex.detection.base import Detector

_REGISTRY: dict[str, Callable[..., Detector] | str] = {
    "none": "envcomplex.detection.base:NoneDetector",
    "darknet": "envcomplex.detection.darknet:DarknetDetector",
    "yolov3-tiny": "envcomplex.detection.darknet:yolov3_tiny",
    "labels": "envcomplex.detection.labels:LabelsDetector",
    "oracle": "envcomplex.sim.oracle:OracleDetector",
    "yolo": "envcomplex.sim.yolo:YoloDetector",
}


def register_detector(name: str, factory: Callable[..., Detector] | str) -> None:
    """Make ``factory`` (or the ``"module:attribute"`` it names) available as ``name``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"detector name must be a non-empty str, got {name!r}")
    _REGISTRY[name] = factory


def available_detectors() -> list[str]:
    """The registered backend names, sorted."""
    return sorted(_REGISTRY)


def _resolve(name: str) -> Callable[..., Detector]:
    factory = _REGISTRY[name]
    if isinstance(factory, str):
        module, _, attribute = factory.partition(":")
        factory = getattr(importlib.import_module(module), attribute)
        _REGISTRY[name] = factory
    return factory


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
    return _resolve(name)(**kwargs)


__all__ = ["available_detectors", "make_detector", "register_detector"]
