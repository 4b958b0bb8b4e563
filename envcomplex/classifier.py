"""A trained ComplexityNet ready for videos: :class:`Classifier`, and the fallback dynamics.

``Classifier.load("complexity-sim")`` (or a ``.safetensors`` path) loads the network, its
numpy copy for batch-1 inference (:class:`~envcomplex.inference.NumpyComplexityNet`) and
its saved JSON, which says what it was trained on (``"trained_on": "simulator"`` for the
shipped weights: :data:`SIMULATOR_WARNING` is then shown with its levels).
:func:`fallback_dynamics` stands in for a video without GPS/IMU.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from envcomplex.data.labels import SEGMENT_S
from envcomplex.inference import NumpyComplexityNet
from envcomplex.model import ComplexityNet, pretrained_path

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
    def rate_hz(self) -> float:
        return self.model.config.dynamics_steps / SEGMENT_S

    @classmethod
    def load(cls, name_or_path: str | os.PathLike[str]) -> Classifier:
        """A shipped name (``complexity-sim``) or a ``.safetensors`` path (JSON beside it)."""
        text = str(name_or_path)
        model = ComplexityNet.from_pretrained(text)
        meta = json.loads(pretrained_path(text).with_suffix(".json").read_text())
        return cls(model, text, meta)

    def describe(self) -> str:
        return f"{self.name} (trained on: {self.trained_on})"

    def probabilities(self, heatmaps: np.ndarray, dynamics: np.ndarray) -> np.ndarray:
        """``(5,)`` level probabilities of one segment: raw heat maps ``(12, H, W)`` and
        dynamics ``(T, 4)`` (what ``ComplexityNet.predict`` gives, in numpy)."""
        net = self.network
        tokens = None if self.model.camera is None else net.frame_tokens(heatmaps)[None]
        return net.classify(tokens, dynamics[None])[0].astype(np.float64)


def fallback_dynamics(model: ComplexityNet, speed_mps: float | None = None) -> np.ndarray:
    """``(T, 4)`` dynamics for a video without an info file: every channel at the training
    mean the classifier stores (a typical drive of its data), the speed set to ``speed_mps``
    when given."""
    c = model.config
    if model.dynamics is not None:
        mean = model.dynamics.normalize.mean.detach().numpy().astype(np.float32)
    else:
        mean = np.zeros(c.dynamics_channels, np.float32)
    row = mean.copy()
    if speed_mps is not None:
        row[1] = speed_mps  # [a_x, v, a_y, yaw_rate]
    return np.repeat(row[None], c.dynamics_steps, axis=0)


__all__ = ["SIMULATOR_WARNING", "Classifier", "fallback_dynamics"]
