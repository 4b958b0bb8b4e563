"""Tests of envcomplex.detection.classes: real-world spellings onto Table I, the road filter."""

from __future__ import annotations

from pathlib import Path

import pytest

from envcomplex.detection.classes import (
    OTHER,
    ROAD_CLASSES,
    VEHICLE_OR_CONTROL,
    VULNERABLE,
    canonical_class,
    is_road_class,
    parse_class_filter,
    table_i_group,
)
from envcomplex.heatmap import class_weight


@pytest.mark.parametrize(
    ("name", "canonical"),
    [
        ("motorbike", "motorcycle"),  # Darknet's coco.names
        ("aeroplane", "airplane"),
        ("motor", "motorcycle"),  # BDD100K
        ("bike", "bicycle"),
        ("Traffic_Light", "traffic light"),
        ("traffic-sign", "traffic sign"),
        ("other person", "pedestrian"),
        ("tvmonitor", "tv"),
        ("car", "car"),
    ],
)
def test_canonical_spelling(name: str, canonical: str) -> None:
    assert canonical_class(name) == canonical


@pytest.mark.parametrize(
    ("name", "group", "weight"),
    [
        ("person", VULNERABLE, 4),
        ("pedestrian", VULNERABLE, 4),
        ("rider", VULNERABLE, 4),
        ("bike", VULNERABLE, 4),
        ("bicycle", VULNERABLE, 4),
        ("motorbike", VEHICLE_OR_CONTROL, 2),  # was weight 1 before the map existed
        ("motor", VEHICLE_OR_CONTROL, 2),
        ("traffic sign", VEHICLE_OR_CONTROL, 2),
        ("stop sign", VEHICLE_OR_CONTROL, 2),
        ("truck", VEHICLE_OR_CONTROL, 2),
        ("aeroplane", OTHER, 1),
        ("dog", OTHER, 1),
        ("kite", OTHER, 1),
    ],
)
def test_table_i_group_and_weight(name: str, group: str, weight: int) -> None:
    assert table_i_group(name) == group
    assert class_weight(name) == weight


def test_every_darknet_coco_name_has_a_group(yolov3_tiny_dir: Path) -> None:
    """All 80 of Darknet's names: the road ones are Table I's first rows or animals."""
    names = (yolov3_tiny_dir / "coco.names").read_text().split("\n")
    names = [n for n in names if n.strip()]
    assert len(names) == 80
    road = [n for n in names if is_road_class(n)]
    assert {"person", "bicycle", "car", "motorbike", "bus", "truck", "traffic light"} <= set(road)
    assert {"clock", "bottle", "kite", "aeroplane", "boat", "tvmonitor"}.isdisjoint(road)
    for n in road:
        assert table_i_group(n) != OTHER or canonical_class(n) in {
            "bird", "cat", "dog", "horse", "sheep", "cow", "elephant", "bear", "zebra", "giraffe"
        }  # fmt: skip
    assert len(road) == 19  # 9 of Table I's first two rows, 10 animals


def test_class_filter_values() -> None:
    assert parse_class_filter("road") == ROAD_CLASSES
    assert parse_class_filter("all") is None and parse_class_filter(None) is None
    assert parse_class_filter("car, Motorbike") == frozenset({"car", "motorcycle"})
    with pytest.raises(ValueError, match="classes must be"):
        parse_class_filter(" , ")


def test_non_str_category_is_a_type_error() -> None:
    with pytest.raises(TypeError, match="category must be a str"):
        canonical_class(3)  # type: ignore[arg-type]
