"""Detection quality: average precision at an IoU threshold (mAP@0.5), VOC style.

Matching per image and class, detections taken in decreasing score: a detection is a true
positive when its best-overlapping unmatched ground-truth box has IoU >= ``iou_threshold``.
With ``min_height_px``, objects too small to be asked of the detector are left out on both
sides, as KITTI's evaluation does: ground-truth boxes lower than it are *ignored* ("don't
care": a detection whose best match is an ignored box counts neither as a true nor as a
false positive, and ignored boxes do not count towards recall), and so are detections lower
than it (a detector is not blamed for a 3 px box on a 2 px object, where one pixel of offset
decides the IoU, nor credited for it). AP is the area
under the precision envelope (all-point interpolation); mAP is the mean over the classes
that have at least one counted ground-truth box.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from envcomplex.detection.base import Detection


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU matrix ``(len(a), len(b))`` of xyxy boxes."""
    a, b = np.asarray(a, np.float64).reshape(-1, 4), np.asarray(b, np.float64).reshape(-1, 4)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(rb - lt, 0, None), axis=2)
    area_a = np.prod(a[:, 2:] - a[:, :2], axis=1)
    area_b = np.prod(b[:, 2:] - b[:, :2], axis=1)
    union = area_a[:, None] + area_b[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


@dataclass(frozen=True)
class APResult:
    """mAP and the AP and ground-truth count of each class."""

    map: float
    ap: dict[str, float]
    n_ground_truth: dict[str, int]


def average_precision(
    predictions: Sequence[Detection],
    ground_truth: Sequence[Detection],
    iou_threshold: float = 0.5,
    min_height_px: float = 0.0,
) -> APResult:
    """mAP of ``predictions`` against ``ground_truth`` (one ``Detection`` each per image).

    Args:
        min_height_px: ground-truth boxes and detections lower than this are ignored (see
            the module doc).

    Example:
        >>> gt = [Detection(np.array([[0, 0, 10, 10]]), ["car"])]
        >>> hit = [Detection(np.array([[1, 0, 10, 10]]), ["car"], np.array([0.9]))]
        >>> average_precision(hit, gt).map
        1.0
    """
    if len(predictions) != len(ground_truth):
        raise ValueError(
            f"{len(predictions)} predictions but {len(ground_truth)} ground-truth images"
        )
    classes = sorted({c for d in ground_truth for c in d.categories})
    ap, counts = {}, {}
    for cls in classes:
        matched = [
            _match_image(pred, gt, cls, iou_threshold, min_height_px)
            for pred, gt in zip(predictions, ground_truth)
        ]
        counts[cls] = sum(n for _, n in matched)
        if counts[cls]:
            ap[cls] = _ap([r for records, _ in matched for r in records], counts[cls])
    mean = float(np.mean(list(ap.values()))) if ap else float("nan")
    return APResult(map=mean, ap=ap, n_ground_truth=counts)


def _match_image(
    pred: Detection, gt: Detection, cls: str, iou_threshold: float, min_height_px: float
) -> tuple[list[tuple[float, bool]], int]:
    """One image's ``(score, is_tp)`` of the counted detections of ``cls``, and its number
    of counted ground-truth boxes of ``cls``."""
    gmask = np.array([c == cls for c in gt.categories], dtype=bool)
    pmask = np.array([c == cls for c in pred.categories], dtype=bool)
    g = gt.boxes[gmask] if len(gt) else np.zeros((0, 4))
    ignored = (g[:, 3] - g[:, 1]) < min_height_px
    p = pred.boxes[pmask] if len(pred) else np.zeros((0, 4))
    s = pred.scores[pmask] if len(pred) else np.zeros(0)
    tall = (p[:, 3] - p[:, 1]) >= min_height_px
    p, s = p[tall], s[tall]
    order = np.argsort(-s, kind="stable")
    iou = box_iou(p[order], g)
    taken = np.zeros(len(g), dtype=bool)
    records = []
    for k, i in enumerate(order):
        if len(g):
            cand = np.where(taken, -1.0, iou[k])
            j = int(np.argmax(cand))
            if cand[j] >= iou_threshold:
                taken[j] = True
                if not ignored[j]:
                    records.append((s[i], True))
                continue
            best_any = int(np.argmax(iou[k]))
            if iou[k, best_any] >= iou_threshold and ignored[best_any]:
                continue  # a second hit on a don't-care box
        records.append((s[i], False))
    return records, int((~ignored).sum())


def _ap(records: list[tuple[float, bool]], n_gt: int) -> float:
    """All-point interpolated AP of ``(score, is_tp)`` records against ``n_gt`` boxes."""
    records = sorted(records, key=lambda r: -r[0])  # stable: ties keep image order
    tp = np.cumsum([r[1] for r in records], dtype=np.float64)
    fp = np.cumsum([not r[1] for r in records], dtype=np.float64)
    recall = tp / n_gt if len(records) else np.zeros(0)
    precision = tp / np.maximum(tp + fp, 1e-12) if len(records) else np.zeros(0)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[1.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    return float(np.sum((mrec[1:] - mrec[:-1]) * mpre[1:]))


def bootstrap_map_interval(
    predictions: Sequence[Detection],
    ground_truth: Sequence[Detection],
    iou_threshold: float = 0.5,
    min_height_px: float = 0.0,
    resamples: int = 200,
    seed: int = 0,
) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the mAP, resampling whole images.

    On a few hundred images a rare class's AP rests on a few dozen boxes; this says how far
    the figure could move on another draw of the same number of images.
    """
    if resamples < 1:
        raise ValueError(f"resamples must be >= 1, got {resamples}")
    if len(predictions) != len(ground_truth):
        raise ValueError(
            f"{len(predictions)} predictions but {len(ground_truth)} ground-truth images"
        )
    # matching is per image: match once, then resample the images' matches
    classes = sorted({c for d in ground_truth for c in d.categories})
    matched = {
        cls: [
            _match_image(pred, gt, cls, iou_threshold, min_height_px)
            for pred, gt in zip(predictions, ground_truth)
        ]
        for cls in classes
    }
    rng = np.random.default_rng(seed)
    n, maps = len(predictions), []
    for _ in range(resamples):
        idx = rng.integers(0, n, n)
        aps = []
        for per_image in matched.values():
            n_gt = sum(per_image[i][1] for i in idx)
            if n_gt:
                aps.append(_ap([r for i in idx for r in per_image[i][0]], n_gt))
        if aps:
            maps.append(float(np.mean(aps)))
    if not maps:
        return float("nan"), float("nan")
    lo, hi = np.percentile(maps, [2.5, 97.5])
    return float(lo), float(hi)


__all__ = ["APResult", "average_precision", "bootstrap_map_interval", "box_iou"]
