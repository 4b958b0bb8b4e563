"""A trained ComplexityNet ready for videos: :class:`Classifier`, and the fallback dynamics.

``Classifier.load("complexity-sim")`` (or a ``.safetensors`` path) loads the network, its
numpy copy for batch-1 inference (:class:`~envcomplex.inference.NumpyComplexityNet`) and
its saved JSON, which says what it was trained on (``"trained_on": "simulator"`` for the
shipped weights: :data:`SIMULATOR_WARNING` is then shown with its levels; ``train`` writes
the store, segments, videos, labels file and base weights of one's own) and, where it was
measured, its :class:`~envcomplex.reach.Reach`. :func:`fallback_dynamics` stands in for a
video without GPS/IMU, in ``predict`` and in training alike.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from envcomplex.data.labels import SEGMENT_S
from envcomplex.inference import NumpyComplexityNet
from envcomplex.model import ComplexityNet, fallback_dynamics, pretrained_path
from envcomplex.reach import REACH_KEY, Reach

SIMULATOR_WARNING = (
    "this classifier was trained in the simulator (highway-env drives labelled by a rubric), "
    "never on real video or people's labels: its levels are not a real-world judgement"
)


@dataclass(frozen=True)
class Classifier:
    """A ComplexityNet, its numpy copy for batch-1 inference, and its saved JSON (``meta``:
    the config and what it was trained on, e.g. ``"trained_on": "simulator"``)."""

    model: ComplexityNet
    name: str
    meta: dict[str, Any] = field(default_factory=dict, repr=False)
    network: NumpyComplexityNet = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "network", NumpyComplexityNet(self.model.eval()))

    @property
    def trained_on(self) -> str:
        """``"simulator"``, another word the JSON gives, or ``"not recorded"``."""
        return str(self.meta.get("trained_on", "not recorded"))

    @property
    def simulator(self) -> bool:
        return self.trained_on == "simulator"

    @property
    def reach(self) -> Reach | None:
        """The training segments' :class:`~envcomplex.reach.Reach`, or None where the
        weights carry none (then nothing is flagged as out of reach)."""
        data = self.meta.get(REACH_KEY)
        return None if data is None else Reach.from_json(data, f"{self.name} ({REACH_KEY})")

    @property
    def rate_hz(self) -> float:
        return self.model.config.dynamics_steps / SEGMENT_S

    @classmethod
    def load(cls, name_or_path: str | os.PathLike[str]) -> Classifier:
        """A shipped name (``complexity-sim``) or a ``.safetensors`` path (JSON beside it).

        Raises:
            FileNotFoundError: no such weights; ValueError: unreadable ones, or a malformed
                reach entry in their JSON.
        """
        text = str(name_or_path)
        model = ComplexityNet.from_pretrained(text)
        meta = json.loads(pretrained_path(text).with_suffix(".json").read_text())
        classifier = cls(model, text, meta)
        _ = classifier.reach  # a malformed entry fails here, not in the middle of a video
        return classifier

    @property
    def weights_sha256(self) -> str:
        """The SHA-256 of the weights file: what ``predict`` records of the classifier."""
        from envcomplex.jobs import file_sha256

        return file_sha256(pretrained_path(self.name))

    def describe(self) -> str:
        return f"{self.name} (trained on: {self.trained_on})"

    def probabilities(self, heatmaps: np.ndarray, dynamics: np.ndarray) -> np.ndarray:
        """``(5,)`` level probabilities of one segment: raw heat maps ``(12, H, W)`` and
        dynamics ``(T, 4)`` (what ``ComplexityNet.predict`` gives, in numpy)."""
        return self.assess(heatmaps, dynamics)[0]

    def assess(self, heatmaps: np.ndarray, dynamics: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`probabilities` ``(5,)`` and the head's hidden features ``(D,)`` of one
        segment (what :meth:`Reach.check <envcomplex.reach.Reach.check>` measures)."""
        net = self.network
        tokens = None if self.model.camera is None else net.frame_tokens(heatmaps)[None]
        features = net.features(tokens, np.asarray(dynamics, np.float32)[None])
        return net.probabilities(features)[0].astype(np.float64), features[0]


__all__ = ["SIMULATOR_WARNING", "Classifier", "fallback_dynamics"]
