"""The five complexity levels as volunteers see them, and the paper's class shares.

The paper defines only the ends of the scale (Table III's score: 0 the least complex,
easy; 4 the most complex, most difficult) and reports the share of each level among its
7,860 labelled samples (Table II). The words for levels 1..3 are ours, written so that
the five steps read as one scale.
"""

from __future__ import annotations

from envcomplex.data.labels import N_LEVELS

LEVEL_DEFINITIONS = (
    "Easy: an empty or nearly empty road, nothing to react to.",
    "Some traffic at a distance; steady driving, little to watch.",
    "Moderate: several road users near the car, or an intersection, merge or lane change.",
    "Busy: dense traffic or pedestrians close by, frequent braking or steering.",
    "Most difficult: crowded, confusing or dangerous; a near miss or a hard manoeuvre.",
)

TABLE_II_PERCENT = (32.84, 44.83, 18.59, 3.23, 0.52)  # the paper's share of each level [%]

QUESTION = (
    "How complex is the driving environment in this 4-second clip, for the driver of the car "
    "the camera is in?"
)
GUIDANCE = (
    "Judge what the driver has to watch and react to: other road users, how near they are "
    "and how they move, the road layout, the weather and light. Use the whole scale; most "
    "clips are 0 or 1, few are 3 or 4."
)
NOT_DRIVING = (
    "Press D before your level when the car is not driving: it stands still for the whole "
    "clip (parked, or waiting at a light or in a jam). The level still counts."
)
KEYS = (
    ("0-4", "give the clip that level and go to the next"),
    ("D", "not driving, for the level about to be given"),
    ("S", "skip: the clip comes back at the end"),
    ("U", "undo your latest answer in this tab"),
    ("Space", "pause or play"),
    (", .", "one frame back or forward (paused)"),
    ("H", "half speed on or off"),
    ("F", "enlarge the video or back"),
)

__all__ = [
    "GUIDANCE",
    "KEYS",
    "LEVEL_DEFINITIONS",
    "NOT_DRIVING",
    "N_LEVELS",
    "QUESTION",
    "TABLE_II_PERCENT",
]
