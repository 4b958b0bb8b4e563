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

__all__ = ["LEVEL_DEFINITIONS", "N_LEVELS", "TABLE_II_PERCENT"]
