"""Weather and light conditions of the dashcam: ``day``, ``night`` and ``rain``.

Each condition is a palette plus the degradations that make detection harder, as BDD's
night and rainy clips do (the paper's Fig. 9 and 10): at night the scene is dark beyond the
ego's headlights, vehicles show mostly their lamps and the sensor is noisy; in rain the
contrast is low, distant objects fade into spray and streaks cross the image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BGR = tuple[int, int, int]


@dataclass(frozen=True)
class Condition:
    """Palette (BGR) and degradations of one condition."""

    name: str
    sky_top: BGR
    sky_horizon: BGR
    ground: BGR  # the verge beyond the road
    road: BGR
    marking: BGR
    vehicle_gain: float  # multiplies the vehicles' own colours
    fog: BGR  # what distant things fade to
    visibility_m: float  # colour blends ``1 - exp(-d / visibility_m)`` of the way to ``fog``
    lamps: bool  # tail lights and headlights glow
    headlight_gain: float  # added brightness of the ego's headlight pool (0: none)
    noise_std: float  # sensor noise, std of the added Gaussian [grey levels]
    contrast: float  # 1: as drawn; lower blends the frame towards ``fog``
    streaks: int  # rain streaks per frame
    blur_px: int  # box blur kernel (0 or 1: none)

    def fade(self, colour: np.ndarray, distance_m: float) -> np.ndarray:
        """``colour`` (BGR float) seen from ``distance_m`` through this condition's air."""
        if math.isinf(self.visibility_m):
            return colour
        k = 1.0 - math.exp(-distance_m / self.visibility_m)
        return colour + k * (np.asarray(self.fog, dtype=np.float64) - colour)


CONDITIONS: dict[str, Condition] = {
    "day": Condition(
        name="day",
        sky_top=(235, 180, 120),
        sky_horizon=(235, 220, 205),
        ground=(95, 135, 115),
        road=(105, 105, 105),
        marking=(235, 235, 235),
        vehicle_gain=1.0,
        fog=(225, 215, 205),
        visibility_m=900.0,
        lamps=False,
        headlight_gain=0.0,
        noise_std=2.0,
        contrast=1.0,
        streaks=0,
        blur_px=0,
    ),
    "night": Condition(
        name="night",
        sky_top=(25, 12, 8),
        sky_horizon=(45, 30, 25),
        ground=(18, 20, 18),
        road=(30, 30, 30),
        marking=(75, 75, 75),
        vehicle_gain=0.25,
        fog=(20, 16, 14),
        visibility_m=45.0,
        lamps=True,
        headlight_gain=45.0,
        noise_std=18.0,
        contrast=1.0,
        streaks=0,
        blur_px=0,
    ),
    "rain": Condition(
        name="rain",
        sky_top=(150, 145, 140),
        sky_horizon=(175, 172, 170),
        ground=(95, 105, 100),
        road=(85, 85, 85),
        marking=(175, 175, 175),
        vehicle_gain=0.75,
        fog=(165, 162, 160),
        visibility_m=70.0,
        lamps=True,
        headlight_gain=0.0,
        noise_std=8.0,
        contrast=0.55,
        streaks=140,
        blur_px=3,
    ),
}


def get_condition(name: str) -> Condition:
    """The condition called ``name``; a ``ValueError`` lists the known ones."""
    if name not in CONDITIONS:
        raise ValueError(f"unknown condition {name!r}; known: {', '.join(CONDITIONS)}")
    return CONDITIONS[name]


__all__ = ["CONDITIONS", "Condition", "get_condition"]
