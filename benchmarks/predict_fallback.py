"""What a video without dynamics costs: classifiers with and without the car's dynamics.

A video without GPS/IMU (or a dynamics CSV) gets the fallback: every dynamics channel at
the classifier's training mean, in ``predict`` and, for samples without dynamics, in
training alike (or a constant ``--speed-kmh`` in ``predict``). This module measures what
that costs on simulator videos the classifiers never saw: a dataset made with another seed
than the training set, its heat maps from the oracle's boxes (``prepare --detector labels``,
as in training), its labels the rubric's scores cut at the shipped classifier's thresholds.
Each sample is classified by ``--classifier`` with its true dynamics, with the fallback and
with constant speeds, and by each ``--compare NAME=WEIGHTS`` (e.g. a camera-only network,
or one trained with half its videos' dynamics withheld) with its true dynamics and the
fallback. Every row's cost is the accuracy and the macro recall lost against
``--classifier`` with true dynamics, in points, with a 95 % paired bootstrap interval that
resamples videos (the segments of one drive are not independent).

    python -m envcomplex.sim.make_dataset --videos 150 --seed 1000000 --out HELDOUT
    python -m envcomplex.prepare --bdd-root HELDOUT --labels HELDOUT/labels.csv \\
        --detector labels --out HELDOUT_STORE
    python -m benchmarks.predict_fallback --data HELDOUT --store HELDOUT_STORE --json PATH
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from benchmarks._common import finish, parser
from envcomplex.cli import UsageError, at_least, run
from envcomplex.data.samples import SampleStore, SampleStoreError
from envcomplex.metrics import classification_report
from envcomplex.predict import Classifier, fallback_dynamics
from envcomplex.sim.rubric import score_to_level

SPEEDS_KMH = (50.0, 90.0, 120.0)
TRAIN_SEEDS = {0}  # the shipped dataset's --seed; its videos are 0..785


def rubric_labels(data: Path, store: SampleStore, thresholds: list[float]) -> np.ndarray:
    """Each sample's level from the dataset's score files, at ``thresholds``."""
    scores: dict[tuple[str, float], float] = {}
    for path in sorted((data / "scores").glob("*.json")):
        drive = json.loads(path.read_text())
        for seg in drive["segments"]:
            scores[(drive["video"], round(float(seg["start_s"]), 3))] = float(seg["score"])
    labels = []
    for i in range(len(store)):
        meta = store.meta(i)
        key = (meta["video"], round(float(meta["start_s"]), 3))
        if key not in scores:
            raise ValueError(f"{data}/scores has no score for {key[0]} at {key[1]} s")
        labels.append(score_to_level(scores[key], thresholds))
    return np.array(labels)


def _predict(classifier: Classifier, store: SampleStore, dynamics: np.ndarray | None) -> np.ndarray:
    """Levels of every sample, with its own dynamics (None) or ``dynamics`` in their place."""
    out = []
    for i in range(len(store)):
        sample = store[i]
        tokens = None
        if classifier.model.camera is not None:
            tokens = classifier.network.frame_tokens(sample.heatmaps)[None]
        d = sample.dynamics if dynamics is None else dynamics
        probs = classifier.network.classify(tokens, np.asarray(d, np.float32)[None])[0]
        out.append(int(np.argmax(probs)))
    return np.array(out)


def _macro_recall(y: np.ndarray, pred: np.ndarray, weights: np.ndarray, n: int = 5) -> np.ndarray:
    """Macro recall under each resample's sample weights ``(n_boot, n_samples)``, over the
    classes the resample holds."""
    right = (y == pred).astype(np.float64)
    recalls = []
    for k in range(n):
        mine = (y == k).astype(np.float64)
        support = weights @ mine
        with np.errstate(invalid="ignore", divide="ignore"):
            recalls.append(np.where(support > 0, (weights @ (mine * right)) / support, np.nan))
    return np.nanmean(np.stack(recalls, 1), axis=1)


def _accuracy(y: np.ndarray, pred: np.ndarray, weights: np.ndarray) -> np.ndarray:
    return (weights @ (y == pred).astype(np.float64)) / weights.sum(1)


def video_weights(groups: np.ndarray, n_boot: int, seed: int) -> np.ndarray:
    """``(n_boot, n_samples)``: how often each sample's video was drawn in each resample of
    the videos with replacement (a video's segments go together)."""
    rng = np.random.default_rng(seed)
    names, index = np.unique(groups.astype(str), return_inverse=True)
    drawn = rng.integers(0, len(names), (n_boot, len(names)))
    counts = np.stack([np.bincount(row, minlength=len(names)) for row in drawn])
    return counts[:, index].astype(np.float64)


def _named(text: str) -> tuple[str, str]:
    name, sep, path = text.partition("=")
    if not sep or not name or not path:
        raise UsageError(f"--compare {text!r} is not NAME=WEIGHTS")
    return name, path


def main(argv: list[str] | None = None) -> dict:
    p = parser("python -m benchmarks.predict_fallback", __doc__.splitlines()[0])
    p.add_argument("--data", type=Path, required=True, help="the held-out make_dataset folder")
    p.add_argument("--store", type=Path, required=True, help="its sample store (labels detector)")
    p.add_argument("--classifier", default="complexity-sim", help="classifier name or path")
    p.add_argument(
        "--compare",
        action="append",
        default=[],
        metavar="NAME=WEIGHTS",
        help="another classifier to compare, with true dynamics and its fallback (repeatable)",
    )
    p.add_argument("--boot", type=at_least(100), default=2000, help="bootstrap resamples")
    args = p.parse_args(argv)
    others = [_named(c) for c in args.compare]
    try:
        classifier = Classifier.load(args.classifier)
        thresholds = classifier.meta["rubric_thresholds"]
        compared = {name: Classifier.load(path) for name, path in others}
        store = SampleStore(args.store)
        y = rubric_labels(args.data, store, thresholds)
    except (ValueError, FileNotFoundError, KeyError, SampleStoreError) as e:
        raise UsageError(str(e)) from None
    seeds = {int(store.meta(i)["video"][3:].split("-")[0]) for i in range(len(store))}
    if seeds & TRAIN_SEEDS:
        raise UsageError("the store holds videos of the classifier's training seed")

    rows = {"true dynamics": (classifier, None), "fallback (training mean)": (
        classifier, fallback_dynamics(classifier.model))}  # fmt: skip
    for kmh in SPEEDS_KMH:
        rows[f"constant {kmh:g} km/h"] = (
            classifier,
            fallback_dynamics(classifier.model, kmh / 3.6),
        )
    for name, other in compared.items():
        rows[f"{name}, true dynamics"] = (other, None)
        rows[f"{name}, fallback"] = (other, fallback_dynamics(other.model))
    figures: dict = {
        "classifier": classifier.describe(),
        "compared": {name: c.describe() for name, c in compared.items()},
        "samples": len(store),
        "videos": len(store.shard_names),
        "levels": np.bincount(y, minlength=5).tolist(),
        "thresholds": thresholds,
        "bootstrap": f"{args.boot} resamples of the videos, paired",
        "rows": list(rows),
    }
    predictions = {name: _predict(c, store, d) for name, (c, d) in rows.items()}
    weights = video_weights(store.groups, args.boot, 0)
    reference = predictions["true dynamics"]
    ref_right = reference == y
    ref_accuracy = _accuracy(y, reference, weights)
    ref_recall = _macro_recall(y, reference, weights)
    for name, pred in predictions.items():
        report = classification_report(y, pred)
        key = name.split(" (")[0].replace(" ", "_").replace("/", "").replace(",", "")
        figures[f"accuracy_{key}"] = report.accuracy
        figures[f"macro_recall_{key}"] = report.macro_recall
        figures[f"qwk_{key}"] = report.quadratic_weighted_kappa
        if name == "true dynamics":
            continue
        right = pred == y
        figures[f"cost_points_{key}"] = 100 * (ref_right.mean() - right.mean())
        costs = 100 * (ref_accuracy - _accuracy(y, pred, weights))
        figures[f"cost_points_{key}_ci95"] = np.percentile(costs, [2.5, 97.5]).tolist()
        figures[f"cost_macro_recall_points_{key}"] = 100 * (
            figures["macro_recall_true_dynamics"] - report.macro_recall
        )
        recall_costs = 100 * (ref_recall - _macro_recall(y, pred, weights))
        figures[f"cost_macro_recall_points_{key}_ci95"] = np.nanpercentile(
            recall_costs, [2.5, 97.5]
        ).tolist()
        figures[f"only_true_right_{key}"] = int((ref_right & ~right).sum())
        figures[f"only_{key}_right"] = int((right & ~ref_right).sum())
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    raise SystemExit(run(main))
