"""Simulator perception for highway-env: a dashcam, detectors on it, and ego dynamics."""

from envcomplex.sim.dashcam import DashcamRenderer

__all__ = ["DashcamRenderer"]
