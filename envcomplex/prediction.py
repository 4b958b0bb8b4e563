"""What a prediction of one video holds (:class:`VideoPrediction`), and its ``segments.csv``.

:func:`envcomplex.predict.predict_video` makes these; :mod:`envcomplex.annotate` draws them.
"""

from __future__ import annotations

import csv
import io
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from envcomplex.data.labels import N_LEVELS
from envcomplex.detection import Detection
from envcomplex.detection.classes import table_i_group

STAGES = ("decode", "detect", "heatmaps", "dynamics", "classify")  # seconds spent in each


@dataclass(frozen=True)
class SegmentPrediction:
    """The classifier's view of one segment.

    Attributes:
        probs: ``(5,)`` probabilities of levels 0..4; ``level`` is their argmax and
            ``expected_level`` their mean.
        partial: the segment is shorter than the classifier's 4 s (a short clip).
        boxes: boxes per class over the segment's keyframes.
        heat_mass, heat_peak: the mean sum and the maximum of its keyframes' heat maps.
        dynamics_source: ``"info"``, ``"csv"`` or ``"fallback"``.
        out_of_reach: why its input lies outside what the classifier was trained on
            (:meth:`Reach.check <envcomplex.reach.Reach.check>`); empty where it lies within,
            or where the weights carry no reach.
    """

    start_s: float
    end_s: float
    partial: bool
    probs: np.ndarray
    level: int
    expected_level: float
    frame_indices: tuple[int, ...]
    boxes: dict[str, int]
    heat_mass: float
    heat_peak: float
    dynamics_source: str
    out_of_reach: tuple[str, ...] = ()


@dataclass
class VideoPrediction:
    """Everything :func:`~envcomplex.predict.predict_video` found in one video."""

    video: str
    fps: float
    header_frames: int
    frames_decoded: int
    image_size: tuple[int, int]
    segments: list[SegmentPrediction] = field(default_factory=list)
    skipped: list[dict[str, str]] = field(default_factory=list)
    keyframes: dict[int, Detection] = field(default_factory=dict)  # frame -> boxes
    seconds: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))
    dynamics: str = "fallback"

    @property
    def duration_s(self) -> float:
        """The header's duration, unless decoding ended before it (then what decoded)."""
        frames = (
            self.frames_decoded if self.skipped else max(self.header_frames, self.frames_decoded)
        )
        return frames / self.fps

    def stats(self) -> dict[str, Any]:
        """Boxes per keyframe, class mix, heat-map mass and peak, and predicted levels."""
        boxes = [len(d) for d in self.keyframes.values()]
        classes = Counter(c for d in self.keyframes.values() for c in d.categories)
        groups = Counter(table_i_group(c) for c in classes.elements())
        levels = Counter(s.level for s in self.segments)
        return {
            "keyframes": len(boxes),
            "boxes_per_keyframe": float(np.mean(boxes)) if boxes else 0.0,
            "keyframes_with_boxes": float(np.mean([b > 0 for b in boxes])) if boxes else 0.0,
            "classes": dict(classes.most_common()),
            "groups": dict(groups.most_common()),
            "heat_mass": float(np.mean([s.heat_mass for s in self.segments] or [0.0])),
            "heat_peak": float(np.max([s.heat_peak for s in self.segments] or [0.0])),
            "levels": [levels.get(k, 0) for k in range(N_LEVELS)],
            "out_of_reach": sum(bool(s.out_of_reach) for s in self.segments),
            "mean_expected_level": float(
                np.mean([s.expected_level for s in self.segments] or [np.nan])
            ),
        }


def segments_csv(prediction: VideoPrediction) -> str:
    """``segments.csv``: one row per segment, the columns of the module docstring."""
    classes = sorted({c for s in prediction.segments for c in s.boxes})
    columns = [
        "start_s",
        "end_s",
        "level",
        *(f"p{k}" for k in range(N_LEVELS)),
        "expected_level",
        "partial",
        "dynamics",
        "heat_mass",
        "heat_peak",
        "out_of_reach",
        "reach",
        "boxes",
        *(f"boxes_{c.replace(' ', '_')}" for c in classes),
    ]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for s in prediction.segments:
        writer.writerow(
            [
                f"{s.start_s:g}",
                f"{s.end_s:g}",
                s.level,
                *(f"{p:.6f}" for p in s.probs),
                f"{s.expected_level:.6f}",
                int(s.partial),
                s.dynamics_source,
                f"{s.heat_mass:.4f}",
                f"{s.heat_peak:.4f}",
                int(bool(s.out_of_reach)),
                "; ".join(s.out_of_reach),
                sum(s.boxes.values()),
                *(s.boxes.get(c, 0) for c in classes),
            ]
        )
    return buffer.getvalue()


__all__ = ["N_LEVELS", "STAGES", "SegmentPrediction", "VideoPrediction", "segments_csv"]
