"""``OracleDetector``: the ground-truth boxes of what the dashcam sees, read from the simulator.

It draws no pixels: the boxes come from ``DashcamRenderer.visible_objects`` (an id buffer of
the same boxes the renderer draws), so fully occluded and out-of-frame objects are gone and
partly occluded ones keep their visible extent. Categories are ``car`` for vehicles and
``obstacle`` for obstacles; every score is 1.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from envcomplex.detection.base import Detection
from envcomplex.sim.camera import CameraConfig
from envcomplex.sim.dashcam import DashcamRenderer, Snapshot


class OracleDetector:
    """Perfect detection from the simulator's state.

    Args:
        width, height: the dashcam's frame size [px]; boxes are in its pixels.
        min_box_px: visible extents narrower or lower than this [px] are not reported;
            None: 4 px at 640 px width, scaled with the width (the renderer's default).
        camera: intrinsics and mounting (the renderer's defaults when omitted).

    Example:
        >>> import gymnasium as gym, highway_env
        >>> env = gym.make("highway-fast-v0")
        >>> _ = env.reset(seed=42)
        >>> det = OracleDetector().detect_env(env)
        >>> set(det.categories) <= {"car", "obstacle"}, det.boxes.shape[1]
        (True, 4)
    """

    needs_pixels = False

    def __init__(
        self,
        width: int = 640,
        height: int = 360,
        min_box_px: float | None = None,
        camera: CameraConfig | None = None,
    ) -> None:
        self._renderer = DashcamRenderer(width, height, min_box_px=min_box_px, camera=camera)
        self.frame_size = (width, height)  # the frame its boxes are in

    def detect_env(self, env: object) -> Detection:
        """The visible objects of ``env``'s current state, in the dashcam's pixels."""
        return self._renderer.visible_objects(env)

    def snapshot(self, env: object) -> Snapshot:
        """What ``detect_env`` would read now, kept for :meth:`detect_snapshots` (cheap)."""
        return self._renderer.snapshot(env)

    def detect_snapshots(self, snapshots: Sequence[Snapshot]) -> list[Detection]:
        """``detect_env`` of each state a :meth:`snapshot` kept, computed together: the same
        boxes as one ``detect_env`` per state, for less (ComplexityObservation takes the
        snapshots of a policy step's keyframes and detects them at its end)."""
        return self._renderer.visible_objects_of(list(snapshots))

    def detect(self, frames: Sequence[np.ndarray]) -> list[Detection]:
        """Not available: the oracle reads the simulator, not images."""
        raise TypeError(
            "OracleDetector reads the simulator, not pixels (needs_pixels is False): "
            "call detect_env(env) instead of detect(frames)"
        )


__all__ = ["OracleDetector"]
