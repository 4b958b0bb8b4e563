"""The "simulated volunteer": a complexity level 0..4 for each window of simulated driving.

BDD100K's labels came from people watching the videos; in the simulator this rubric stands
in for them. It judges what the dashcam shows: the oracle's boxes
(:class:`~envcomplex.sim.detectors.oracle.OracleDetector`) in a window's 12 keyframes, and
whether the ego has crashed. :func:`keyframe_view` measures a keyframe (``traffic``: objects in view,
counted by their height; ``coverage``: the share of the image their boxes cover);
:func:`window_features` reduces a window to four numbers; the score is

    score = traffic / 3 + coverage / 0.03 + approach / 0.002 + 2 * crashed

and :func:`score_to_level` cuts it at four thresholds, which :func:`calibrate_thresholds`
places so that a dataset's levels follow the paper's Table II. Why these measurements, and
what the rubric is not: docs/simulator.md ("The rubric").

Example:
    >>> import numpy as np
    >>> view = keyframe_view(np.array([[200, 150, 400, 250]]), (640, 360))
    >>> score_to_level(window_score([view, view], crashed=False))
    1

``python -m envcomplex.sim.rubric`` calibrates the thresholds on simulated windows
(:mod:`envcomplex.sim.rubric.calibrate`).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

TABLE_II_FREQUENCIES = (0.3284, 0.4483, 0.1859, 0.0323, 0.0052)  # paper, levels 0..4
# The thresholds of the shipped classifier's labels: calibrated to Table II on the 7,833
# segments of its dataset (`python -m envcomplex.sim.make_dataset --videos 786 --seed 0`,
# DIR/rubric.json). Other datasets calibrate their own; `python -m envcomplex.sim.rubric`
# calibrates on quick simulated windows.
DEFAULT_THRESHOLDS = (2.0008, 5.4237, 9.0623, 13.5495)

WHOLE_OBJECT_HEIGHT = 1 / 36  # of the image height: a box this tall counts as one object
TRAFFIC_UNIT = 3.0  # objects
COVERAGE_UNIT = 0.03  # share of the image
APPROACH_UNIT = 0.002  # share of the image per keyframe
CRASH_POINTS = 2.0


@dataclass(frozen=True)
class KeyframeView:
    """What the rubric measures in one keyframe (see the module docstring)."""

    traffic: float  # objects in view, counted by their height
    coverage: float  # share of the image their boxes cover


def keyframe_view(boxes: np.ndarray, image_size: tuple[int, int]) -> KeyframeView:
    """Measure one keyframe from the oracle's ``(N, 4)`` boxes ``[x1, y1, x2, y2]`` in the
    pixels of an image of ``image_size = (width, height)``."""
    width, height = image_size
    if width <= 0 or height <= 0:
        raise ValueError(f"image_size must be positive, got {image_size}")
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    w = np.clip(b[:, 2] - b[:, 0], 0, None)
    h = np.clip(b[:, 3] - b[:, 1], 0, None)
    return KeyframeView(
        traffic=float(np.clip(h / (height * WHOLE_OBJECT_HEIGHT), 0, 1).sum()),
        coverage=float((w * h).sum() / (width * height)),
    )


def window_features(views: Sequence[KeyframeView], crashed: bool) -> dict[str, float]:
    """The four numbers a window of keyframes is scored by (see the module docstring)."""
    if not views:
        raise ValueError("window_features needs at least one keyframe")
    coverage = np.array([v.coverage for v in views])
    growth = np.clip(np.diff(coverage), 0, None)
    return {
        "traffic": float(np.mean([v.traffic for v in views])),
        "coverage": float(coverage.mean()),
        "approach": float(growth.mean()) if len(growth) else 0.0,
        "crashed": float(bool(crashed)),
    }


FEATURE_NAMES = tuple(window_features([KeyframeView(0.0, 0.0)], False))


def features_score(features: Mapping[str, float]) -> float:
    """The rubric's score of a window's :func:`window_features`.

    Raises:
        ValueError: a feature is missing.
    """
    missing = [k for k in FEATURE_NAMES if k not in features]
    if missing:
        raise ValueError(f"rubric features miss {missing}")
    f = features
    return float(
        f["traffic"] / TRAFFIC_UNIT
        + f["coverage"] / COVERAGE_UNIT
        + f["approach"] / APPROACH_UNIT
        + CRASH_POINTS * bool(f["crashed"])
    )


def window_score(views: Sequence[KeyframeView], crashed: bool) -> float:
    """The rubric's score of a window of keyframes (see the module docstring)."""
    return features_score(window_features(views, crashed))


class RubricWindow:
    """The rubric's last ``n_keyframes`` keyframes of driving, scored as the classifier
    sees its window: one not yet full repeats its first keyframe, as the classifier pads.

    Example:
        >>> window = RubricWindow(12, (640, 360))
        >>> window.extend([np.array([[200, 150, 400, 250]])])
        >>> window.score(crashed=False) == window_score([window.views[0]] * 12, crashed=False)
        True
    """

    def __init__(self, n_keyframes: int, image_size: tuple[int, int]) -> None:
        self.image_size = image_size
        self.views: deque[KeyframeView] = deque(maxlen=n_keyframes)

    def clear(self) -> None:
        self.views.clear()

    def extend(self, boxes: Iterable[np.ndarray]) -> None:
        """Add the keyframes of ``boxes`` (each an ``(N, 4)`` array in ``image_size``)."""
        self.views.extend(keyframe_view(b, self.image_size) for b in boxes)

    def score(self, crashed: bool) -> float:
        """The rubric's score of the window that ends at the last keyframe added."""
        views = list(self.views)
        if not views:
            raise ValueError("a window of no keyframes has no score: extend it first")
        views = [views[0]] * (self.views.maxlen - len(views)) + views  # type: ignore[operator]
        return window_score(views, crashed=crashed)


def score_to_level(score: float, thresholds: Sequence[float] = DEFAULT_THRESHOLDS) -> int:
    """Level 0..4: the number of thresholds the score reaches."""
    t = np.asarray(thresholds, dtype=float)
    if t.shape != (4,) or not np.all(np.diff(t) > 0):
        raise ValueError(f"thresholds must be 4 increasing values, got {list(thresholds)}")
    if not math.isfinite(score):
        raise ValueError(f"score must be finite, got {score}")
    return int(np.searchsorted(t, score, side="right"))


def calibrate_thresholds(
    scores: Sequence[float], frequencies: Sequence[float] = TABLE_II_FREQUENCIES
) -> tuple[float, float, float, float]:
    """Thresholds that split ``scores`` into levels with the given ``frequencies``.

    Each threshold is the quantile at the cumulative frequency of the levels below it, so
    ``score_to_level`` then reproduces the frequencies up to ties.
    """
    s = np.asarray(scores, dtype=float)
    p = np.asarray(frequencies, dtype=float)
    if s.ndim != 1 or len(s) < 20 or not np.isfinite(s).all():
        raise ValueError(f"need at least 20 finite scores to calibrate, got {s.shape}")
    if p.shape != (5,) or (p <= 0).any() or not math.isclose(p.sum(), 1.0, abs_tol=1e-3):
        raise ValueError(f"frequencies must be 5 positive shares summing to 1, got {list(p)}")
    cuts = np.quantile(s, np.cumsum(p)[:4])
    for k in range(1, 4):  # ties in the scores: keep the thresholds strictly increasing
        cuts[k] = max(cuts[k], np.nextafter(cuts[k - 1], math.inf))
    return tuple(float(c) for c in cuts)  # type: ignore[return-value]


__all__ = [
    "DEFAULT_THRESHOLDS",
    "FEATURE_NAMES",
    "TABLE_II_FREQUENCIES",
    "KeyframeView",
    "RubricWindow",
    "calibrate_thresholds",
    "features_score",
    "keyframe_view",
    "score_to_level",
    "window_features",
    "window_score",
]
