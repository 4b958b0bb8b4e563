"""Tests of envcomplex.heatmap: Algorithm 1 with the exact discretisation of the spec."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from envcomplex.heatmap import (
    class_weight,
    heat_map,
    heat_map_reference,
    heat_maps,
    render_overlay,
)

GRID = (128, 72)  # image == output grid: pixel coordinates are cell coordinates


@pytest.mark.parametrize(
    ("category", "n"),
    [
        ("pedestrian", 4),
        ("Person", 4),
        ("rider", 4),
        ("cyclist", 4),
        ("BICYCLE", 4),
        ("car", 2),
        ("truck", 2),
        ("bus", 2),
        ("train", 2),
        ("motorcycle", 2),
        ("vehicle", 2),
        ("traffic light", 2),
        ("Traffic Sign", 2),
        ("stop sign", 2),
        ("traffic_light", 2),
        ("obstacle", 1),
        ("dog", 1),
        ("", 1),
    ],
)
def test_class_weight(category: str, n: int) -> None:
    assert class_weight(category) == n


def test_class_weight_rejects_non_str() -> None:
    with pytest.raises(TypeError, match="category must be a str"):
        class_weight(3)  # type: ignore[arg-type]


def test_one_cell_box() -> None:
    heat = heat_map([[10, 20, 11, 21]], ["car"], GRID)
    assert heat.shape == (72, 128) and heat.dtype == np.float32
    expected = math.sqrt(2) * math.exp(math.sqrt(2))  # x_h = y_v = 0
    assert heat[20, 10] == pytest.approx(expected, rel=1e-6)
    assert np.count_nonzero(heat) == 1


def test_one_column_box() -> None:
    heat = heat_map([[5, 30, 6, 33]], ["person"], GRID)  # column 5, rows 30..32, n = 4
    e = math.exp(2.0)  # exp(sqrt(4) * cos(0))
    # rows sit at y_v = -pi/2, 0, pi/2: z_v = 1, e, 1; the single column has x_h = 0: z_h = e
    expected = [math.sqrt(e**2 + 1), math.sqrt(2) * e, math.sqrt(e**2 + 1)]
    np.testing.assert_allclose(heat[30:33, 5], expected, rtol=1e-6)
    assert np.count_nonzero(heat) == 3


def test_three_by_three_box() -> None:
    heat = heat_map([[40, 50, 43, 53]], ["dog"], GRID)  # n = 1
    e = math.e
    corner, edge, centre = math.sqrt(2), math.sqrt(1 + e**2), math.sqrt(2) * e
    expected = [[corner, edge, corner], [edge, centre, edge], [corner, edge, corner]]
    np.testing.assert_allclose(heat[50:53, 40:43], expected, rtol=1e-6)
    assert np.count_nonzero(heat) == 9


def test_scaling_to_the_grid() -> None:
    # 1280x720 -> 128x72 is a factor of 10: [95, 200, 121, 215] covers columns 9..12
    # (floor 9.5, ceil 12.1 - 1) and rows 20..21 (floor 20.0, ceil 21.5 - 1).
    heat = heat_map([[95, 200, 121, 215]], ["car"], (1280, 720))
    rows, cols = np.nonzero(heat)
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (20, 21, 9, 12)


def test_weights_scale_the_peak() -> None:
    peaks = [heat_map([[10, 10, 11, 11]], [c], GRID).max() for c in ("dog", "car", "person")]
    for peak, n in zip(peaks, (1, 2, 4)):
        assert peak == pytest.approx(math.sqrt(2) * math.exp(math.sqrt(n)), rel=1e-6)


def test_overlapping_boxes_add() -> None:
    a, b = [10, 10, 30, 25], [20, 15, 40, 40]
    both = heat_map([a, b], ["car", "person"], GRID)
    np.testing.assert_allclose(
        both, heat_map([a], ["car"], GRID) + heat_map([b], ["person"], GRID), rtol=1e-6
    )


def test_no_boxes_gives_zeros() -> None:
    heat = heat_map(np.zeros((0, 4)), [], (1280, 720))
    assert heat.shape == (72, 128) and not heat.any()


def test_box_partly_outside_is_clipped_and_peaks_on_its_visible_part() -> None:
    heat = heat_map([[-10, -5, 3, 2]], ["car"], GRID)  # visible: columns 0..2, rows 0..1
    rows, cols = np.nonzero(heat)
    assert (rows.max(), cols.max()) == (1, 2)
    assert heat[0, 1] == heat[:, :3].max()  # the centre column of the visible part
    np.testing.assert_allclose(heat, heat_map_reference([[-10, -5, 3, 2]], ["car"], GRID))


@pytest.mark.parametrize("box", [[200, 10, 210, 20], [-30, -30, -1, -1], [10, 80, 20, 90]])
def test_box_wholly_outside_is_skipped(box: list[float]) -> None:
    assert not heat_map([box], ["car"], GRID).any()


def test_zero_width_box_on_a_cell_border_covers_nothing() -> None:
    assert not heat_map([[10, 10, 10, 20]], ["car"], GRID).any()


@pytest.mark.parametrize(
    ("boxes", "categories", "message"),
    [
        ([[1, 2, 3]], ["car"], r"shape \(N, 4\)"),
        ([[[1, 2, 3, 4]]], ["car"], r"shape \(N, 4\)"),
        ([[0, 0, 5, 5], [1, 1, np.nan, 4]], ["car", "car"], "box 1 is not finite"),
        ([[0, 0, 5, 5], [1, 1, np.inf, 4]], ["car", "car"], "box 1 is not finite"),
        ([[0, 0, 5, 5], [0, 0, 5, 5], [6, 1, 5, 4]], ["a", "b", "c"], "box 2 has x2 < x1"),
        ([[0, 6, 5, 5]], ["car"], "box 0 has x2 < x1 or y2 < y1"),
        ([[0, 0, 5, 5]], ["car", "bus"], "1 boxes, 2 categories"),
        ([[0, 0, 5, 5]], "car", "not a str"),
        ([[0, 0, 5, 5]], [7], "box 0"),
    ],
)
def test_bad_input_raises_naming_the_box(boxes, categories, message) -> None:
    with pytest.raises(ValueError, match=message):
        heat_map(boxes, categories, GRID)
    with pytest.raises(ValueError, match=message):
        heat_map_reference(boxes, categories, GRID)


@pytest.mark.parametrize("size", [(0, 72), (128,), (128.5, 72), (-1, 3), "ab"])
def test_bad_sizes(size) -> None:
    with pytest.raises(ValueError, match="image_size"):
        heat_map([[0, 0, 5, 5]], ["car"], size)
    with pytest.raises(ValueError, match="out_size"):
        heat_map([[0, 0, 5, 5]], ["car"], GRID, out_size=size)


coordinate = st.floats(-200, 1500, allow_nan=False)
box = st.tuples(coordinate, coordinate, st.floats(0, 700), st.floats(0, 500)).map(
    lambda b: [b[0], b[1], b[0] + b[2], b[1] + b[3]]
)
category = st.sampled_from(["car", "person", "traffic light", "dog", "bicycle", "obstacle"])


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(box, category), max_size=12),
    st.sampled_from([(128, 72), (64, 36), (97, 41), (320, 180)]),
)
def test_fast_equals_reference(items, out_size) -> None:
    boxes = [b for b, _ in items]
    cats = [c for _, c in items]
    fast = heat_map(boxes, cats, (1280, 720), out_size)
    ref = heat_map_reference(boxes, cats, (1280, 720), out_size)
    np.testing.assert_allclose(fast, ref, rtol=1e-5, atol=1e-5)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.lists(st.tuples(box, category), max_size=6), min_size=1, max_size=5))
def test_batched_equals_per_frame(frames) -> None:
    boxes = [[b for b, _ in f] for f in frames]
    cats = [[c for _, c in f] for f in frames]
    batch = heat_maps(boxes, cats, (1280, 720))
    assert batch.shape == (len(frames), 72, 128)
    for f in range(len(frames)):
        np.testing.assert_allclose(batch[f], heat_map(boxes[f], cats[f], (1280, 720)), rtol=1e-6)


def test_batched_errors_name_the_frame() -> None:
    with pytest.raises(ValueError, match="frame 1: box 0 is not finite"):
        heat_maps([[[0, 0, 1, 1]], [[np.nan, 0, 1, 1]]], [["car"], ["car"]], GRID)
    with pytest.raises(ValueError, match="2 vs 1 frames"):
        heat_maps([[], []], [[]], GRID)


def test_batched_with_no_frames() -> None:
    assert heat_maps([], [], GRID).shape == (0, 72, 128)


def test_render_overlay_colours_only_heated_cells() -> None:
    image = np.full((360, 640, 3), 90, dtype=np.uint8)
    heat = heat_map([[0, 0, 64, 36]], ["car"], GRID)  # top-left quarter of the grid
    out = render_overlay(image, heat)
    assert out.shape == image.shape and out.dtype == np.uint8
    assert (out[200:, 400:] == 90).all()  # no heat: unchanged
    assert (out[:180, :320] != 90).any(axis=2).mean() > 0.9
    assert (image == 90).all()  # input untouched


def test_render_overlay_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="uint8"):
        render_overlay(np.zeros((10, 10), np.uint8), np.zeros((4, 4)))
    with pytest.raises(ValueError, match="2-D"):
        render_overlay(np.zeros((10, 10, 3), np.uint8), np.zeros(4))
    with pytest.raises(ValueError, match="alpha"):
        render_overlay(np.zeros((10, 10, 3), np.uint8), np.zeros((4, 4)), alpha=2)
