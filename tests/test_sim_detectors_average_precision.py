"""average_precision: VOC-style AP with don't-care boxes."""

from __future__ import annotations

import numpy as np
import pytest

from envcomplex.detection import Detection
from envcomplex.sim.detectors.average_precision import average_precision, box_iou


def _det(boxes, cats, scores=None):
    boxes = np.array(boxes, float).reshape(-1, 4)
    return Detection(boxes, cats, np.ones(len(boxes)) if scores is None else np.array(scores))


def test_box_iou():
    iou = box_iou(
        np.array([[0, 0, 10, 10]]), np.array([[0, 0, 10, 10], [5, 0, 15, 10], [20, 20, 30, 30]])
    )
    np.testing.assert_allclose(iou, [[1.0, 1 / 3, 0.0]])


def test_perfect_and_missed():
    gt = [_det([[0, 0, 10, 10], [20, 0, 30, 10]], ["car", "car"])]
    assert (
        average_precision(
            [_det([[0, 0, 10, 10], [20, 0, 30, 10]], ["car"] * 2, [0.9, 0.8])], gt
        ).map
        == 1.0
    )
    half = average_precision([_det([[0, 0, 10, 10]], ["car"], [0.9])], gt)
    assert half.map == pytest.approx(0.5) and half.n_ground_truth == {"car": 2}


def test_false_positive_ranked_first_lowers_ap():
    gt = [_det([[0, 0, 10, 10]], ["car"])]
    pred = [_det([[50, 50, 60, 60], [0, 0, 10, 10]], ["car", "car"], [0.9, 0.5])]
    assert average_precision(pred, gt).map == pytest.approx(0.5)  # recall 1 at precision 1/2


def test_wrong_class_and_duplicates_are_false_positives():
    gt = [_det([[0, 0, 10, 10]], ["car"])]
    pred = [_det([[0, 0, 10, 10], [0, 0, 10, 10]], ["car", "car"], [0.9, 0.8])]
    assert average_precision(pred, gt).map == 1.0  # the duplicate ranks after full recall
    pred = [_det([[0, 0, 10, 10]], ["obstacle"], [0.9])]
    assert average_precision(pred, gt).map == 0.0


def test_ignored_small_boxes_count_neither_way():
    gt = [_det([[0, 0, 10, 10], [40, 40, 43, 43]], ["car", "car"])]
    pred = [_det([[40, 40, 43, 43], [0, 0, 10, 10]], ["car", "car"], [0.9, 0.5])]
    res = average_precision(pred, gt, min_height_px=5)
    assert res.map == 1.0 and res.n_ground_truth == {"car": 1}
    assert average_precision(pred, gt).map == 1.0
    assert average_precision([_det([[0, 0, 10, 10]], ["car"], [0.5])], gt).map == pytest.approx(0.5)


def test_detections_below_min_height_count_neither_way():
    gt = [_det([[0, 0, 10, 10], [40, 40, 42, 42]], ["car", "car"])]
    # a confident 4 px box off a 2 px object (IoU 0.25): a false positive unless ignored
    pred = [_det([[40, 40, 44, 44], [0, 0, 10, 10]], ["car", "car"], [0.9, 0.5])]
    assert average_precision(pred, gt, min_height_px=5).map == 1.0
    # counted: the small object is missed, and the false positive outranks the hit
    assert average_precision(pred, gt, min_height_px=0).map == pytest.approx(0.25)
    # a tall enough detection off a small object still counts as a false positive
    pred = [_det([[40, 40, 46, 46], [0, 0, 10, 10]], ["car", "car"], [0.9, 0.5])]
    assert average_precision(pred, gt, min_height_px=5).map == pytest.approx(0.5)


def test_mean_over_classes_with_ground_truth():
    gt = [_det([[0, 0, 10, 10], [20, 0, 30, 10]], ["car", "obstacle"])]
    pred = [_det([[0, 0, 10, 10]], ["car"], [0.9])]
    res = average_precision(pred, gt)
    assert res.ap == {"car": 1.0, "obstacle": 0.0} and res.map == 0.5


def test_length_mismatch():
    with pytest.raises(ValueError, match="ground-truth"):
        average_precision([Detection.empty()], [])


def test_bootstrap_interval_brackets_the_map_and_narrows_with_more_images():
    from envcomplex.sim.detectors.average_precision import bootstrap_map_interval

    rng = np.random.default_rng(0)

    def images(n):
        gt, pred = [], []
        for _ in range(n):
            gt.append(_det([[0, 0, 10, 10]], ["car"]))
            hit = rng.random() < 0.7  # a hit or a confident miss elsewhere
            box = [0, 0, 10, 10] if hit else [50, 50, 60, 60]
            pred.append(_det([box], ["car"], [rng.random()]))
        return pred, gt

    pred, gt = images(40)
    lo, hi = bootstrap_map_interval(pred, gt, resamples=300)
    assert lo < average_precision(pred, gt).map < hi
    assert bootstrap_map_interval(pred, gt, resamples=300) == (lo, hi)  # seeded
    big_lo, big_hi = bootstrap_map_interval(*images(400), resamples=300)
    assert big_hi - big_lo < hi - lo
    with pytest.raises(ValueError, match="resamples"):
        bootstrap_map_interval(pred, gt, resamples=0)
