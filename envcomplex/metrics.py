"""Classification metrics for ordinal complexity levels, laid out like the paper's Table IV."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from envcomplex.plotting import pyplot, save_png


@dataclass(frozen=True)
class ClassificationReport:
    """Metrics of one set of predictions.

    Attributes:
        accuracy: share of correct predictions, 0..1.
        per_class_accuracy: recall of each true class, ``(n_classes,)``; NaN where a class
            has no samples (the "Acc (%)" row of Table IV).
        confusion: ``(n_classes, n_classes)`` counts, ``confusion[true, pred]``.
        macro_f1: mean F1 over the classes that occur in ``y_true`` or ``y_pred``.
        macro_recall: mean of ``per_class_accuracy`` over the classes that have samples.
        quadratic_weighted_kappa: Cohen's kappa with quadratic weights (levels are ordinal);
            1 is perfect agreement, 0 is chance. NaN when it is undefined (one class only).
    """

    accuracy: float
    per_class_accuracy: np.ndarray
    confusion: np.ndarray
    macro_f1: float
    macro_recall: float
    quadratic_weighted_kappa: float

    @property
    def n_classes(self) -> int:
        return len(self.per_class_accuracy)

    @property
    def support(self) -> np.ndarray:
        """Number of samples of each true class."""
        return self.confusion.sum(axis=1)

    def to_dict(self) -> dict:
        """Plain-Python form for JSON (NaN stays float NaN; write with envcomplex.io)."""
        return {
            "accuracy": self.accuracy,
            "per_class_accuracy": [float(v) for v in self.per_class_accuracy],
            "confusion": self.confusion.tolist(),
            "macro_f1": self.macro_f1,
            "macro_recall": self.macro_recall,
            "quadratic_weighted_kappa": self.quadratic_weighted_kappa,
        }

    def to_markdown(self) -> str:
        """The layout of Table IV: predicted classes as rows, true classes as columns, and a
        last row "Acc (%)" with the recall of each true class."""
        n = self.n_classes
        names = [f"Class {k}" for k in range(n)]
        lines = ["|         | " + " | ".join(names) + " |", "|" + "---|" * (n + 1)]
        for pred in range(n):
            cells = [str(int(self.confusion[true, pred])) for true in range(n)]
            lines.append(f"| {names[pred]} | " + " | ".join(cells) + " |")
        acc = ["–" if math.isnan(v) else f"{100 * v:.2f}" for v in self.per_class_accuracy]
        lines.append("| Acc (%) | " + " | ".join(acc) + " |")
        return "\n".join(lines)


def _as_labels(values: Sequence[int] | np.ndarray, name: str, n_classes: int) -> np.ndarray:
    arr = np.asarray(values)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        not_integer = ~np.isfinite(arr) | (arr != np.round(arr))
        if not_integer.any():
            bad = int(np.argmax(not_integer))
            raise ValueError(f"{name}[{bad}] = {arr[bad].item()!r} is not an integer label")
    arr = arr.astype(np.int64)
    out = (arr < 0) | (arr >= n_classes)
    if out.any():
        bad = int(np.argmax(out))
        raise ValueError(f"{name}[{bad}] = {arr[bad]} is outside 0..{n_classes - 1}")
    return arr


def quadratic_weighted_kappa(confusion: np.ndarray) -> float:
    """Cohen's kappa with weights ``(i - j)**2 / (n - 1)**2`` from a confusion matrix."""
    confusion = np.asarray(confusion, dtype=np.float64)
    n = confusion.shape[0]
    total = confusion.sum()
    if total == 0 or n < 2:
        return math.nan
    i, j = np.indices((n, n))
    weights = (i - j) ** 2 / (n - 1) ** 2
    expected = np.outer(confusion.sum(axis=1), confusion.sum(axis=0)) / total
    denominator = (weights * expected).sum()
    if denominator == 0:
        return math.nan
    return float(1.0 - (weights * confusion).sum() / denominator)


def classification_report(
    y_true: Sequence[int] | np.ndarray, y_pred: Sequence[int] | np.ndarray, n_classes: int = 5
) -> ClassificationReport:
    """Accuracy, per-class accuracy, confusion matrix, macro F1 and quadratic weighted kappa.

    Raises:
        ValueError: the two label arrays differ in length, are empty, or hold a label outside
            ``0..n_classes-1``.

    Example:
        >>> r = classification_report([0, 1, 2, 2], [0, 1, 2, 1])
        >>> r.accuracy, r.confusion.shape
        (0.75, (5, 5))
    """
    if n_classes < 1:
        raise ValueError(f"n_classes must be >= 1, got {n_classes}")
    t = _as_labels(y_true, "y_true", n_classes)
    p = _as_labels(y_pred, "y_pred", n_classes)
    if len(t) != len(p):
        raise ValueError(f"y_true and y_pred differ in length: {len(t)} vs {len(p)}")
    if len(t) == 0:
        raise ValueError("y_true and y_pred are empty")
    confusion = np.zeros((n_classes, n_classes), dtype=np.int64)
    np.add.at(confusion, (t, p), 1)
    support = confusion.sum(axis=1)
    predicted = confusion.sum(axis=0)
    hits = np.diag(confusion).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        recall = np.where(support > 0, hits / support, np.nan)
        precision = np.where(predicted > 0, hits / predicted, 0.0)
        recall0 = np.nan_to_num(recall, nan=0.0)
        f1 = np.where(precision + recall0 > 0, 2 * precision * recall0 / (precision + recall0), 0)
    present = (support > 0) | (predicted > 0)
    return ClassificationReport(
        accuracy=float(hits.sum() / len(t)),
        per_class_accuracy=recall,
        confusion=confusion,
        macro_f1=float(f1[present].mean()),
        macro_recall=float(np.nanmean(recall)),
        quadratic_weighted_kappa=quadratic_weighted_kappa(confusion),
    )


def plot_confusion(
    report: ClassificationReport, path: str | Path, title: str = "Confusion matrix"
) -> Path:
    """Write the confusion matrix as a PNG heat map (true classes as columns, as Table IV)."""
    plt = pyplot()

    n = report.n_classes
    table = report.confusion.T  # rows: predicted, columns: true
    column_total = np.maximum(table.sum(axis=0, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(1.2 * n + 2, 1.1 * n + 1.5), dpi=120)
    ax.imshow(table / column_total, cmap="Blues", vmin=0, vmax=1)
    for pred in range(n):
        for true in range(n):
            share = table[pred, true] / column_total[0, true]
            colour = "white" if share > 0.6 else "black"
            ax.text(true, pred, str(table[pred, true]), ha="center", va="center", color=colour)
    ax.set_xticks(range(n), [f"{k}" for k in range(n)])
    ax.set_yticks(range(n), [f"{k}" for k in range(n)])
    ax.set_xlabel("true class")
    ax.set_ylabel("predicted class")
    ax.set_title(f"{title}\naccuracy {100 * report.accuracy:.2f} %")
    fig.tight_layout()
    return save_png(fig, path)


__all__ = [
    "ClassificationReport",
    "classification_report",
    "plot_confusion",
    "quadratic_weighted_kappa",
]
