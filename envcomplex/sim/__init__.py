"""Simulator perception for highway-env: a dashcam, detectors on it, and ego dynamics."""
