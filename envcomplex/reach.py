"""A classifier's reach: what its training inputs looked like, and which segments lie outside.

A classifier answers every segment with confident-looking probabilities, also for traffic it
never saw. :class:`Reach` keeps, with the weights (their ``.json``, key ``"reach"``), three
descriptions of the training segments, and :meth:`Reach.check` says in words where a new
segment leaves them:

- **classes never seen**: classes detected in the segment of which the training keyframes
  held no box (the simulator has cars and obstacles; a city has pedestrians and buses);
- **heat beyond the training range**: the segment's heat-map mass (the sum of a keyframe's
  heat, averaged over its keyframes) or peak (its largest value) above the training
  segments' largest;
- **a distance in feature space**: the root-mean-square z-score of the head's hidden layer
  (:meth:`NumpyComplexityNet.features`) against the training segments' mean and spread per
  unit, above its 99.5th percentile over the training segments (so 0.5 % of those are
  flagged by this test alone).

``train`` measures it on its training samples; ``python -m envcomplex.reach --classifier W
--data STORE`` measures it for weights made elsewhere (the shipped ``complexity-sim``, from
its regenerated training store) and writes it into ``W``'s JSON.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from envcomplex.cli import ArgumentParser, UsageError, run
from envcomplex.data.samples import SampleStore, SampleStoreError
from envcomplex.inference import NumpyComplexityNet
from envcomplex.io import atomic_write_json

REACH_KEY = "reach"  # where the weights' JSON keeps it
TESTS = ("classes never seen", "heat mass", "heat peak", "feature distance")  # in check's order
DISTANCE_QUANTILE = 0.995  # of the training distances: the limit of the feature test
_STD_FLOOR = 0.05  # a unit's spread is at least this share of the mean spread


def _beyond(value: float, limit: float) -> bool:
    """``value`` above ``limit`` by more than float32 rounding (a training segment classified
    again, batch 1 instead of batched, gives its own numbers to about 1e-6)."""
    return value > limit + 1e-5 * max(abs(limit), 1.0)


def test_of(reason: str) -> str:
    """Which of :data:`TESTS` a reason of :meth:`Reach.check` comes from."""
    return next(t for t in TESTS if reason.startswith(t))


def heat_stats(heatmaps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heat-map mass (a keyframe's sum, mean over keyframes) and peak of ``(..., K, H, W)``."""
    heat = np.asarray(heatmaps, np.float64)
    return heat.sum(axis=(-1, -2)).mean(-1), heat.max(axis=(-1, -2, -3))


@dataclass(frozen=True)
class Reach:
    """What a classifier's training segments looked like (the module docstring).

    Attributes:
        segments: how many training segments it describes.
        classes: boxes per class over their keyframes; None where the store recorded none.
        heat_mass, heat_peak: ``(smallest, largest)`` over the segments.
        feature_mean, feature_std: ``(D,)`` per unit of the head's hidden layer.
        distance_limit: the training distances' 99.5th percentile.
        distance_median: their median, for scale.
    """

    segments: int
    classes: dict[str, int] | None
    heat_mass: tuple[float, float]
    heat_peak: tuple[float, float]
    feature_mean: np.ndarray
    feature_std: np.ndarray
    distance_limit: float
    distance_median: float

    def distance(self, features: np.ndarray) -> np.ndarray:
        """Root-mean-square z-score of ``features (..., D)`` against the training segments."""
        z = (np.asarray(features, np.float64) - self.feature_mean) / self.feature_std
        return np.sqrt((z * z).mean(-1))

    def check(
        self,
        classes: Mapping[str, int],
        heat_mass: float,
        heat_peak: float,
        features: np.ndarray,
    ) -> list[str]:
        """Why one segment lies outside the training segments (empty: it lies within).

        Args:
            classes: its boxes per (canonical) class over its keyframes.
            heat_mass, heat_peak: :func:`heat_stats` of its heat maps.
            features: its :meth:`NumpyComplexityNet.features` ``(D,)``.
        """
        reasons = []
        if self.classes is not None:
            unseen = sorted(c for c, n in classes.items() if n and not self.classes.get(c))
            if unseen:
                reasons.append(f"classes never seen: {', '.join(unseen)}")
        if _beyond(heat_mass, self.heat_mass[1]):
            reasons.append(f"heat mass {heat_mass:.3g} > training max {self.heat_mass[1]:.3g}")
        if _beyond(heat_peak, self.heat_peak[1]):
            reasons.append(f"heat peak {heat_peak:.3g} > training max {self.heat_peak[1]:.3g}")
        distance = float(self.distance(features))
        if _beyond(distance, self.distance_limit):
            reasons.append(
                f"feature distance {distance:.2f} > {self.distance_limit:.2f} "
                f"(training 99.5th percentile)"
            )
        return reasons

    def describe(self) -> str:
        """One line for a command's first lines."""
        classes = "not recorded" if self.classes is None else ", ".join(sorted(self.classes))
        return (
            f"{self.segments} training segments; classes {classes}; heat mass up to "
            f"{self.heat_mass[1]:.3g}, peak up to {self.heat_peak[1]:.3g}; feature distance "
            f"up to {self.distance_limit:.2f}"
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "segments": self.segments,
            "classes": self.classes,
            "heat_mass": list(self.heat_mass),
            "heat_peak": list(self.heat_peak),
            "feature_mean": [float(f"{v:.7g}") for v in self.feature_mean],
            "feature_std": [float(f"{v:.7g}") for v in self.feature_std],
            "distance_limit": self.distance_limit,
            "distance_median": self.distance_median,
            "distance_quantile": DISTANCE_QUANTILE,
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any], where: str) -> Reach:
        """Raises ValueError naming ``where`` for a malformed entry."""
        try:
            classes = data["classes"]
            return cls(
                segments=int(data["segments"]),
                classes=None if classes is None else {str(k): int(v) for k, v in classes.items()},
                heat_mass=(float(data["heat_mass"][0]), float(data["heat_mass"][1])),
                heat_peak=(float(data["heat_peak"][0]), float(data["heat_peak"][1])),
                feature_mean=np.asarray(data["feature_mean"], np.float64),
                feature_std=np.asarray(data["feature_std"], np.float64),
                distance_limit=float(data["distance_limit"]),
                distance_median=float(data["distance_median"]),
            )
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as e:
            raise ValueError(f"{where}: malformed {REACH_KEY!r} entry ({e})") from None


def measure(
    network: NumpyComplexityNet,
    store: SampleStore,
    indices: Sequence[int] | np.ndarray,
    fallback: np.ndarray | None,
    chunk: int = 128,
) -> Reach:
    """The :class:`Reach` of ``network`` over the store's samples ``indices`` (samples
    without dynamics get ``fallback``, as in training).

    Raises:
        ValueError: no samples.
    """
    indices = np.asarray(indices, np.int64)
    if len(indices) == 0:
        raise ValueError("a reach needs at least one training sample")
    masses, peaks, features = [], [], []
    classes: Counter[str] | None = Counter()
    for start in range(0, len(indices), chunk):
        part = indices[start : start + chunk]
        heat, dyn, _ = store.batch(part, fallback)
        mass, peak = heat_stats(heat)
        masses.append(mass)
        peaks.append(peak)
        tokens = None
        if network.camera is not None:
            b, k, h, w = heat.shape
            tokens = network.frame_tokens(heat.reshape(b * k, h, w)).reshape(b, k, -1)
        features.append(network.features(tokens, dyn))
        for i in part:
            boxes = store.meta(int(i)).get("boxes")
            if boxes is None:
                classes = None
            elif classes is not None:
                classes.update({str(c): int(n) for c, n in boxes.items()})
    mass, peak = np.concatenate(masses), np.concatenate(peaks)
    feats = np.concatenate(features).astype(np.float64)
    mean = feats.mean(0)
    std = feats.std(0)
    std = np.maximum(std, _STD_FLOOR * float(std.mean()) + 1e-9)
    reach = Reach(
        segments=len(indices),
        classes=None if classes is None else dict(sorted(classes.items())),
        heat_mass=(float(mass.min()), float(mass.max())),
        heat_peak=(float(peak.min()), float(peak.max())),
        feature_mean=mean,
        feature_std=std,
        distance_limit=0.0,
        distance_median=0.0,
    )
    distances = reach.distance(feats)
    limit = float(np.quantile(distances, DISTANCE_QUANTILE, method="higher"))
    return Reach(**{**reach.__dict__, "distance_limit": limit,
                    "distance_median": float(np.median(distances))})  # fmt: skip


# ---------------------------------------------------------------------------------------
# Command line


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="python -m envcomplex.reach",
        description="Measure a classifier's reach on its training store and write it into the "
        "weights' JSON, so that predict flags segments outside it.",
    )
    p.add_argument(
        "--classifier", required=True, help="shipped classifier name or .safetensors path"
    )
    p.add_argument("--data", type=Path, required=True, help="the sample store it was trained on")
    return p


def _main(argv: Sequence[str] | None) -> int:
    from envcomplex.model import ComplexityNet, fallback_dynamics, pretrained_path

    args = build_parser().parse_args(argv)
    try:
        model = ComplexityNet.from_pretrained(args.classifier)
        store = SampleStore(args.data)
        store.verify()
    except (ValueError, FileNotFoundError, SampleStoreError) as e:
        raise UsageError(str(e)) from None
    if len(store) == 0:
        raise UsageError(f"--data {args.data}: the store holds no samples")
    network = NumpyComplexityNet(model)
    reach = measure(network, store, np.arange(len(store)), fallback_dynamics(model))
    path = pretrained_path(args.classifier).with_suffix(".json")
    meta = json.loads(path.read_text())
    meta[REACH_KEY] = {**reach.to_json(), "store": str(args.data)}
    atomic_write_json(path, meta)
    print(reach.describe())
    print(f"wrote the reach into {path}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m envcomplex.reach``; 2 after one ``error:`` line for bad input."""
    return run(_main, argv)


__all__ = [
    "DISTANCE_QUANTILE",
    "REACH_KEY",
    "TESTS",
    "Reach",
    "heat_stats",
    "main",
    "measure",
    "test_of",
]

if __name__ == "__main__":
    raise SystemExit(main())
