"""Baselines the network must beat: majority class, object-count thresholds, and a
gradient-boosting or logistic model on hand-made clip features.

Features of a clip (:data:`FEATURE_NAMES`): mean detections per keyframe, total heat (sum
over keyframes and pixels), mean and std of the speed, max |a_y| and max |yaw rate|. The
detections per keyframe come from ``meta["n_boxes"]``, which the data pipelines write; a
sample without it gets an estimate, the number of connected regions of non-zero heat per
keyframe (an undercount where boxes overlap), and :func:`clip_features` says how many. A
sample without dynamics gets the mean dynamics features of the samples that have them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from envcomplex.data.samples import SampleStore

FEATURE_NAMES = (
    "boxes_per_keyframe",
    "total_heat",
    "speed_mean_mps",
    "speed_std_mps",
    "max_abs_a_y_mps2",
    "max_abs_yaw_rate_radps",
)


@dataclass(frozen=True)
class ClipFeatures:
    """Features ``(n, 6)`` of samples, and how many box counts were estimated."""

    values: np.ndarray
    n_estimated_boxes: int


def estimate_box_count(heatmaps: np.ndarray) -> np.ndarray:
    """Connected regions of non-zero heat in each keyframe ``(K, H, W) -> (K,)``."""
    return np.array([ndimage.label(frame > 0)[1] for frame in heatmaps], dtype=np.float64)


def clip_features(
    store: SampleStore, indices: np.ndarray | None = None, chunk: int = 128
) -> ClipFeatures:
    """:data:`FEATURE_NAMES` of ``indices`` (all samples by default), one pass over the store."""
    indices = np.arange(len(store)) if indices is None else np.asarray(indices, np.int64)
    out = np.zeros((len(indices), len(FEATURE_NAMES)), np.float64)
    estimated = 0
    for start in range(0, len(indices), chunk):
        part = indices[start : start + chunk]
        heat, dyn, _ = store.batch(part)
        for row, (i, h) in enumerate(zip(part, heat)):
            counts = store.meta(int(i)).get("n_boxes")
            if counts is None:
                counts = estimate_box_count(h)
                estimated += 1
            out[start + row, 0] = float(np.mean(counts))
        out[start : start + len(part), 1] = heat.sum(axis=(1, 2, 3))
        speed = dyn[:, :, 1]
        out[start : start + len(part), 2] = speed.mean(1)
        out[start : start + len(part), 3] = speed.std(1)
        out[start : start + len(part), 4] = np.abs(dyn[:, :, 2]).max(1)
        out[start : start + len(part), 5] = np.abs(dyn[:, :, 3]).max(1)
    missing = ~store.has_dynamics[indices]
    if missing.any():  # as the network's fallback: a typical drive of those that have them
        real = out[~missing, 2:]
        out[missing, 2:] = real.mean(0) if len(real) else 0.0
    return ClipFeatures(out, estimated)


def _check_fit(x: np.ndarray, y: np.ndarray, w: np.ndarray | None) -> np.ndarray:
    if len(x) != len(y) or len(y) == 0:
        raise ValueError(f"need as many labels as samples (> 0), got {len(x)} and {len(y)}")
    w = np.ones(len(y)) if w is None else np.asarray(w, np.float64)
    if w.shape != (len(y),) or (w < 0).any():
        raise ValueError(f"sample_weight must be {len(y)} non-negative numbers")
    return w


class MajorityClass:
    """Always the most frequent training class."""

    name = "majority class"

    def __init__(self, n_classes: int) -> None:
        self.n_classes = n_classes
        self.label = 0

    def fit(self, x: np.ndarray, y: np.ndarray, sample_weight: np.ndarray | None = None):
        _check_fit(x, y, None)
        self.label = int(np.bincount(y, minlength=self.n_classes).argmax())
        return self

    def predict(self, x: np.ndarray) -> np.ndarray:
        return np.full(len(x), self.label, dtype=np.int64)


class ObjectCountThresholds:
    """Level = number of thresholds the mean detections per keyframe reaches.

    The ``n_classes - 1`` thresholds are fit exactly: the non-decreasing assignment of
    levels to the sorted counts that maximises (weighted) training accuracy, by dynamic
    programming, with each threshold halfway between neighbouring counts.
    """

    name = "object-count thresholds"

    def __init__(self, n_classes: int, column: int = 0) -> None:
        self.n_classes, self.column = n_classes, column
        self.thresholds = np.full(n_classes - 1, np.inf)

    def fit(self, x: np.ndarray, y: np.ndarray, sample_weight: np.ndarray | None = None):
        w = _check_fit(x, y, sample_weight)
        values, group = np.unique(np.asarray(x)[:, self.column], return_inverse=True)
        n_values, k = len(values), self.n_classes
        gain = np.zeros((n_values, k))
        np.add.at(gain, (group, np.asarray(y, np.int64)), w)
        score = np.zeros((n_values, k))
        came_from = np.zeros((n_values, k), np.int64)  # best level of the previous value
        score[0] = gain[0]
        for g in range(1, n_values):
            best_prev = np.maximum.accumulate(score[g - 1])
            arg_prev = np.array([int(np.argmax(score[g - 1][: c + 1])) for c in range(k)])
            score[g] = gain[g] + best_prev
            came_from[g] = arg_prev
        levels = np.zeros(n_values, np.int64)
        levels[-1] = int(np.argmax(score[-1]))
        for g in range(n_values - 1, 0, -1):
            levels[g - 1] = came_from[g, levels[g]]
        thresholds = np.full(k - 1, np.inf)
        for level in range(1, k):
            above = np.flatnonzero(levels >= level)
            if len(above) == 0:
                continue
            first = above[0]
            thresholds[level - 1] = (
                -np.inf if first == 0 else 0.5 * (values[first - 1] + values[first])
            )
        self.thresholds = thresholds
        return self

    def predict(self, x: np.ndarray) -> np.ndarray:
        counts = np.asarray(x)[:, self.column]
        return np.searchsorted(self.thresholds, counts, side="right").astype(np.int64)


class FeatureModel:
    """Gradient boosting (``"gbm"``) or logistic regression (``"logistic"``) on all features."""

    def __init__(self, kind: str, seed: int) -> None:
        from sklearn.ensemble import HistGradientBoostingClassifier
        from sklearn.linear_model import LogisticRegression
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler

        if kind == "gbm":
            self.model = HistGradientBoostingClassifier(
                max_iter=100, max_leaf_nodes=15, random_state=seed
            )
            self.name = "gradient boosting on features"
        elif kind == "logistic":
            self.model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000))
            self.name = "logistic regression on features"
        else:
            raise ValueError(f"feature model kind must be 'gbm' or 'logistic', got {kind!r}")
        self.kind = kind

    def fit(self, x: np.ndarray, y: np.ndarray, sample_weight: np.ndarray | None = None):
        w = _check_fit(x, y, sample_weight)
        key = "logisticregression__sample_weight" if self.kind == "logistic" else "sample_weight"
        self.model.fit(x, y, **{key: w})
        return self

    def predict(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(self.model.predict(x), dtype=np.int64)


def make_baselines(n_classes: int, seed: int) -> list:
    """Every baseline, unfitted, in the order the reports list them."""
    return [
        MajorityClass(n_classes),
        ObjectCountThresholds(n_classes),
        FeatureModel("gbm", seed),
        FeatureModel("logistic", seed),
    ]


__all__ = [
    "FEATURE_NAMES",
    "ClipFeatures",
    "FeatureModel",
    "MajorityClass",
    "ObjectCountThresholds",
    "clip_features",
    "estimate_box_count",
    "make_baselines",
]
