"""What a detector returns (``Detection``) and what a detector is (``Detector``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class Detection:
    """The objects found in one frame.

    Attributes:
        boxes: ``(N, 4)`` float32 ``[x1, y1, x2, y2]`` in pixels of the frame.
        categories: the class name of each box (``"car"``, ``"person"``, ...).
        scores: ``(N,)`` float32 confidences in ``[0, 1]``.

    Example:
        >>> d = Detection(np.array([[10, 20, 50, 60]]), ["car"], np.array([0.9]))
        >>> len(d), d.boxes.shape
        (1, (1, 4))
    """

    boxes: np.ndarray
    categories: list[str]
    scores: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.float32))

    def __post_init__(self) -> None:
        boxes = np.asarray(self.boxes, dtype=np.float32)
        if boxes.size == 0:
            boxes = boxes.reshape(0, 4)
        if boxes.ndim != 2 or boxes.shape[1] != 4:
            raise ValueError(f"Detection.boxes must have shape (N, 4), got {boxes.shape}")
        categories = list(self.categories)
        if len(categories) != len(boxes):
            raise ValueError(f"Detection has {len(boxes)} boxes but {len(categories)} categories")
        scores = np.asarray(self.scores, dtype=np.float32).reshape(-1)
        if scores.size == 0 and len(boxes):
            scores = np.ones(len(boxes), dtype=np.float32)
        if len(scores) != len(boxes):
            raise ValueError(f"Detection has {len(boxes)} boxes but {len(scores)} scores")
        object.__setattr__(self, "boxes", boxes)
        object.__setattr__(self, "categories", categories)
        object.__setattr__(self, "scores", scores)

    def __len__(self) -> int:
        return len(self.boxes)

    @classmethod
    def empty(cls) -> Detection:
        """A frame with no objects."""
        return cls(np.zeros((0, 4), dtype=np.float32), [], np.zeros(0, dtype=np.float32))


@runtime_checkable
class Detector(Protocol):
    """Anything that turns frames into detections.

    ``needs_pixels`` is False for detectors that read the simulator instead of the image
    (the oracle); callers may then skip rendering.
    """

    needs_pixels: bool

    def detect(self, frames: Sequence[np.ndarray]) -> list[Detection]:
        """One ``Detection`` per frame (BGR uint8 ``(H, W, 3)`` images)."""
        ...


@runtime_checkable
class SceneDetector(Protocol):
    """A detector that reads the simulator's state instead of pixels (``needs_pixels`` False).

    ``detect_env(env)`` returns the ``Detection`` of the env's current dashcam view.
    """

    needs_pixels: bool

    def detect_env(self, env: Any) -> Detection:
        """The ``Detection`` of ``env``'s current state."""
        ...


class NoneDetector:
    """Detects nothing: for dynamics-only studies and tests."""

    needs_pixels = False

    def detect(self, frames: Sequence[np.ndarray]) -> list[Detection]:
        return [Detection.empty() for _ in frames]


__all__ = ["Detection", "Detector", "NoneDetector", "SceneDetector"]
