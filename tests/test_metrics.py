"""Tests of envcomplex.metrics: hand-derived numbers and the paper's Table IV."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sklearn.metrics import cohen_kappa_score, f1_score

from envcomplex.metrics import classification_report, plot_confusion

# The paper's Table IV: rows are predicted classes, columns true classes.
TABLE_IV = np.array(
    [
        [482, 24, 5, 0, 1],
        [30, 659, 28, 9, 1],
        [11, 21, 245, 1, 0],
        [3, 0, 4, 42, 0],
        [0, 0, 0, 0, 6],
    ]
)


def _labels_from(table_pred_by_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y_true, y_pred = [], []
    for pred, row in enumerate(table_pred_by_true):
        for true, count in enumerate(row):
            y_true += [true] * int(count)
            y_pred += [pred] * int(count)
    return np.array(y_true), np.array(y_pred)


def test_hand_derived_report() -> None:
    y_true = [0, 0, 0, 1, 1, 2, 2, 2, 2, 4]
    y_pred = [0, 0, 1, 1, 2, 2, 2, 2, 0, 4]
    r = classification_report(y_true, y_pred)
    assert r.accuracy == pytest.approx(7 / 10)
    # recall per true class: 2/3, 1/2, 3/4, no samples, 1/1
    np.testing.assert_allclose(r.per_class_accuracy, [2 / 3, 1 / 2, 3 / 4, np.nan, 1.0])
    assert r.confusion[0].tolist() == [2, 1, 0, 0, 0]
    assert r.confusion[2].tolist() == [1, 0, 3, 0, 0]
    assert r.confusion.sum() == 10
    # precision: class 0: 2/3, class 1: 1/2, class 2: 3/4, class 4: 1 -> F1 = recall here
    assert r.macro_f1 == pytest.approx((2 / 3 + 1 / 2 + 3 / 4 + 1) / 4)
    assert r.macro_recall == pytest.approx((2 / 3 + 1 / 2 + 3 / 4 + 1) / 4)
    assert r.support.tolist() == [3, 2, 4, 0, 1]


def test_agrees_with_sklearn_on_random_labels() -> None:
    rng = np.random.default_rng(3)
    y_true = rng.integers(0, 5, 400)
    y_pred = np.where(rng.random(400) < 0.6, y_true, rng.integers(0, 5, 400))
    r = classification_report(y_true, y_pred)
    assert r.quadratic_weighted_kappa == pytest.approx(
        cohen_kappa_score(y_true, y_pred, weights="quadratic")
    )
    assert r.macro_f1 == pytest.approx(f1_score(y_true, y_pred, average="macro"))


def test_kappa_is_one_for_perfect_and_penalises_far_errors_more() -> None:
    y = np.array([0, 1, 2, 3, 4] * 10)
    assert classification_report(y, y).quadratic_weighted_kappa == pytest.approx(1.0)
    near = classification_report(y, np.clip(y + 1, 0, 4)).quadratic_weighted_kappa
    far = classification_report(y, np.clip(y + 3, 0, 4)).quadratic_weighted_kappa
    assert near > far


def test_table_iv_reproduced() -> None:
    r = classification_report(*_labels_from(TABLE_IV))
    assert round(100 * r.accuracy, 2) == 91.22  # the paper's headline figure
    # The paper's Acc row is 91.64, 93.61, 86.88, 80.77, 75.00; 482/526 rounds to 91.63.
    assert [round(100 * v, 2) for v in r.per_class_accuracy] == [91.63, 93.61, 86.88, 80.77, 75.0]
    np.testing.assert_array_equal(r.confusion.T, TABLE_IV)


def test_table_iv_markdown_layout() -> None:
    md = classification_report(*_labels_from(TABLE_IV)).to_markdown().splitlines()
    assert md[0] == "|         | Class 0 | Class 1 | Class 2 | Class 3 | Class 4 |"
    assert md[2] == "| Class 0 | 482 | 24 | 5 | 0 | 1 |"  # predicted 0, by true class
    assert md[3] == "| Class 1 | 30 | 659 | 28 | 9 | 1 |"
    assert md[-1] == "| Acc (%) | 91.63 | 93.61 | 86.88 | 80.77 | 75.00 |"
    assert len(md) == 2 + 5 + 1


def test_markdown_marks_classes_without_samples() -> None:
    md = classification_report([0, 1], [0, 1], n_classes=3).to_markdown()
    assert md.splitlines()[-1] == "| Acc (%) | 100.00 | 100.00 | – |"


@pytest.mark.parametrize(
    ("y_true", "y_pred", "message"),
    [
        ([0, 5], [0, 1], r"y_true\[1\] = 5 is outside 0..4"),
        ([0, 1], [0, -1], r"y_pred\[1\] = -1 is outside 0..4"),
        ([0, 1.5], [0, 1], r"y_true\[1\] = 1.5 is not an integer"),
        ([0, 1, 2], [0, 1], "differ in length"),
        ([], [], "empty"),
        ([[0, 1]], [[0, 1]], "1-D"),
    ],
)
def test_bad_labels(y_true, y_pred, message) -> None:
    with pytest.raises(ValueError, match=message):
        classification_report(y_true, y_pred)


def test_kappa_undefined_for_one_class() -> None:
    assert math.isnan(classification_report([2, 2], [2, 2]).quadratic_weighted_kappa)


def test_to_dict_round_trips_numbers() -> None:
    d = classification_report([0, 1, 1], [0, 1, 0]).to_dict()
    assert d["confusion"][1] == [1, 1, 0, 0, 0]
    assert d["accuracy"] == pytest.approx(2 / 3)


def test_plot_confusion_writes_a_png(tmp_path) -> None:
    path = plot_confusion(classification_report(*_labels_from(TABLE_IV)), tmp_path / "cm.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    assert not list(tmp_path.glob(".*tmp"))
