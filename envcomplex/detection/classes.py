"""Detector class names from the real world, mapped onto the paper's Table I.

Detectors spell the same object differently: Darknet's ``coco.names`` says ``motorbike``
and ``aeroplane``, COCO's own list ``motorcycle`` and ``airplane``, BDD100K ``motor``,
``bike``, ``rider`` and ``traffic sign``. :func:`canonical_class` gives one spelling,
:func:`table_i_group` the row of Table I it falls in, and the heat map's weight follows
from the group (:data:`TABLE_I_WEIGHTS`; :func:`envcomplex.heatmap.class_weight`).

Table I weighs pedestrians and cyclists 4, vehicles, traffic signs and traffic lights 2,
and "anything else" 1. A COCO detector's "anything else" is 60-odd classes of household
objects (bottle, clock, kite, ...), which on a dashcam are mostly false positives.
:data:`ROAD_CLASSES` is the filter a real detector applies by default (its ``classes``
argument, ``"road"``): the road users and traffic control of Table I's first two rows,
plus animals, which can step onto the road (weight 1, Table I's last row). ``classes=
"all"`` keeps every class with Table I's weight 1 for the rest, as the paper's formula is.
"""

from __future__ import annotations

import functools

VULNERABLE = "vulnerable road user"  # Table I: n = 4 (pedestrian, cyclist)
VEHICLE_OR_CONTROL = "vehicle or traffic control"  # n = 2 (vehicle, traffic sign, light)
OTHER = "other"  # n = 1

TABLE_I_WEIGHTS: dict[str, int] = {VULNERABLE: 4, VEHICLE_OR_CONTROL: 2, OTHER: 1}

# Other spellings -> the one used here (COCO's, where COCO has the class).
SYNONYMS: dict[str, str] = {
    "motorbike": "motorcycle",  # Darknet's coco.names, VOC
    "motor": "motorcycle",  # BDD100K (2018 labels)
    "bike": "bicycle",  # BDD100K (2018 labels)
    "aeroplane": "airplane",  # Darknet's coco.names, VOC
    "sofa": "couch",
    "tvmonitor": "tv",
    "diningtable": "dining table",
    "pottedplant": "potted plant",
    "other person": "pedestrian",  # BDD100K (2020 labels)
    "other vehicle": "vehicle",  # BDD100K (2020 labels)
}

_GROUPS: dict[str, frozenset[str]] = {
    VULNERABLE: frozenset({"person", "pedestrian", "rider", "cyclist", "bicycle"}),
    VEHICLE_OR_CONTROL: frozenset(
        {
            "car",
            "truck",
            "bus",
            "train",
            "motorcycle",
            "vehicle",
            "trailer",
            "traffic light",
            "traffic sign",
            "stop sign",
        }
    ),
}

ANIMALS = frozenset(
    {"bird", "cat", "dog", "horse", "sheep", "cow", "elephant", "bear", "zebra", "giraffe"}
)
ROAD_CLASSES: frozenset[str] = _GROUPS[VULNERABLE] | _GROUPS[VEHICLE_OR_CONTROL] | ANIMALS


@functools.lru_cache(maxsize=1024)
def _canonical(name: str) -> str:
    key = " ".join(name.replace("_", " ").replace("-", " ").lower().split())
    return SYNONYMS.get(key, key)


def canonical_class(name: str) -> str:
    """One spelling of a detector's class name: lower case, ``_``/``-`` as spaces, synonyms
    resolved (``motorbike`` -> ``motorcycle``, ``Traffic_Light`` -> ``traffic light``).

    Example:
        >>> canonical_class("motorbike"), canonical_class("Traffic_Light"), canonical_class("bike")
        ('motorcycle', 'traffic light', 'bicycle')
    """
    if not isinstance(name, str):
        raise TypeError(f"category must be a str, got {type(name).__name__}: {name!r}")
    return _canonical(name)


@functools.lru_cache(maxsize=1024)
def _group(canonical: str) -> str:
    for group, names in _GROUPS.items():
        if canonical in names:
            return group
    return OTHER


def table_i_group(name: str) -> str:
    """The row of Table I a class falls in: :data:`VULNERABLE`, :data:`VEHICLE_OR_CONTROL`
    or :data:`OTHER`.

    Example:
        >>> table_i_group("rider"), table_i_group("motorbike"), table_i_group("kite")
        ('vulnerable road user', 'vehicle or traffic control', 'other')
    """
    return _group(canonical_class(name))


def is_road_class(name: str) -> bool:
    """Whether the ``"road"`` filter keeps this class (:data:`ROAD_CLASSES`)."""
    return canonical_class(name) in ROAD_CLASSES


def parse_class_filter(value: str | frozenset[str] | None) -> frozenset[str] | None:
    """A detector's ``classes`` argument -> the canonical names to keep (None: keep all).

    ``"road"`` is :data:`ROAD_CLASSES`, ``"all"`` (or None) keeps every class, anything
    else is a comma-separated list of names (``"car,truck,person"``).
    """
    if value is None or (isinstance(value, str) and value.strip().lower() == "all"):
        return None
    if isinstance(value, str):
        if value.strip().lower() == "road":
            return ROAD_CLASSES
        names = [v for v in (s.strip() for s in value.split(",")) if v]
        if not names:
            raise ValueError(f"classes must be 'road', 'all' or a list of names, got {value!r}")
        return frozenset(canonical_class(n) for n in names)
    return frozenset(canonical_class(n) for n in value)


__all__ = [
    "ANIMALS",
    "OTHER",
    "ROAD_CLASSES",
    "SYNONYMS",
    "TABLE_I_WEIGHTS",
    "VEHICLE_OR_CONTROL",
    "VULNERABLE",
    "canonical_class",
    "is_road_class",
    "parse_class_filter",
    "table_i_group",
]
