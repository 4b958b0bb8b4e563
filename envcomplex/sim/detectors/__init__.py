"""The simulator's detectors, how they are scored, and how the YOLO is trained.

- :mod:`~envcomplex.sim.detectors.oracle`: ``OracleDetector``, the ground-truth boxes of
  what the dashcam sees, read from the simulator (the rubric's and the dataset's labels).
- :mod:`~envcomplex.sim.detectors.yolo`: ``YoloDetector``, the compact YOLO on dashcam
  frames, and its network.
- :mod:`~envcomplex.sim.detectors.average_precision`: mAP@0.5 of boxes against the oracle's.
- :mod:`~envcomplex.sim.detectors.train_yolo`: ``python -m
  envcomplex.sim.detectors.train_yolo``, the YOLO's training and held-out evaluation.

Importing this package (``import envcomplex.sim`` does) registers ``"oracle"`` and
``"yolo"`` with :func:`envcomplex.detection.make_detector`; the YOLO's module, and torch
with it, is imported only when one is made.
"""

from __future__ import annotations

from typing import Any

from envcomplex.detection.base import Detector
from envcomplex.detection.registry import register_detector
from envcomplex.sim.detectors.oracle import OracleDetector


def _yolo(**kwargs: Any) -> Detector:
    from envcomplex.sim.detectors.yolo import YoloDetector

    return YoloDetector(**kwargs)


register_detector("oracle", OracleDetector)
register_detector("yolo", _yolo)

__all__ = ["OracleDetector"]
