"""Simulator perception for highway-env: a dashcam, detectors on it, and ego dynamics.

Importing it registers the simulator's detectors (``"oracle"``, ``"yolo"``) with
:func:`envcomplex.detection.make_detector` (:mod:`envcomplex.sim.detectors`).
"""

from envcomplex.sim import detectors  # noqa: F401  (registers "oracle" and "yolo")
from envcomplex.sim.dashcam import DashcamRenderer

__all__ = ["DashcamRenderer"]
