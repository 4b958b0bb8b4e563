"""What a video without GPS/IMU costs: the classifier with and without the car's dynamics.

``python -m envcomplex.predict`` falls back, when a video has no info file, to dynamics at
the classifier's training mean (or at a constant ``--speed-kmh``). This module measures
what that costs on simulator videos the classifier never saw: a dataset made with another
seed than its training set, its heat maps from the oracle's boxes (``prepare --detector
labels``, as in training), its labels the rubric's scores cut at the classifier's own
thresholds. Each sample is classified with its true dynamics, with the fallback, and with
constant speeds; the cost is the accuracy lost, with a paired bootstrap interval.

    python -m envcomplex.sim.make_dataset --videos 60 --seed 1000000 --out HELDOUT
    python -m envcomplex.prepare --bdd-root HELDOUT --labels HELDOUT/labels.csv \\
        --detector labels --out HELDOUT_STORE
    python -m benchmarks.predict_fallback --data HELDOUT --store HELDOUT_STORE --json PATH
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from benchmarks._common import finish, parser
from envcomplex.data.samples import SampleStore, SampleStoreError
from envcomplex.metrics import classification_report
from envcomplex.predict import Classifier, fallback_dynamics
from envcomplex.sim.rubric import score_to_level

SPEEDS_KMH = (50.0, 90.0, 120.0)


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


def main(argv: list[str] | None = None) -> dict:
    p = parser("python -m benchmarks.predict_fallback", __doc__.splitlines()[0])
    p.add_argument("--data", type=Path, required=True, help="the held-out make_dataset folder")
    p.add_argument("--store", type=Path, required=True, help="its sample store (labels detector)")
    p.add_argument("--classifier", default="complexity-sim", help="classifier name or path")
    args = p.parse_args(argv)
    try:
        classifier = Classifier.load(args.classifier)
        thresholds = classifier.meta["rubric_thresholds"]
        store = SampleStore(args.store)
        y = rubric_labels(args.data, store, thresholds)
    except (ValueError, FileNotFoundError, KeyError, SampleStoreError) as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    train_seeds = {0}  # the shipped dataset's --seed; its videos are 0..785
    seeds = {int(store.meta(i)["video"][3:].split("-")[0]) for i in range(len(store))}
    if seeds & train_seeds:
        print("error: the store holds videos of the classifier's training seed", file=sys.stderr)
        raise SystemExit(2)

    variants = {
        "true dynamics": None,
        "fallback (training mean)": fallback_dynamics(classifier.model),
    }
    for kmh in SPEEDS_KMH:
        variants[f"constant {kmh:g} km/h"] = fallback_dynamics(classifier.model, kmh / 3.6)
    figures: dict = {
        "classifier": classifier.describe(),
        "samples": len(store),
        "videos": len(store.shard_names),
        "levels": np.bincount(y, minlength=5).tolist(),
        "thresholds": thresholds,
    }
    predictions = {name: [] for name in variants}
    for i in range(len(store)):
        sample = store[i]
        tokens = classifier.network.frame_tokens(sample.heatmaps)[None]
        for name, dyn in variants.items():
            d = sample.dynamics if dyn is None else dyn
            probs = classifier.network.classify(tokens, np.asarray(d, np.float32)[None])[0]
            predictions[name].append(int(np.argmax(probs)))
    truth_right = np.array(predictions["true dynamics"]) == y
    rng = np.random.default_rng(0)
    resamples = rng.integers(0, len(y), (2000, len(y)))  # paired bootstrap over samples
    for name, pred in predictions.items():
        report = classification_report(y, pred)
        key = name.split(" (")[0].replace(" ", "_").replace("/", "")
        figures[f"accuracy_{key}"] = report.accuracy
        figures[f"macro_recall_{key}"] = report.macro_recall
        figures[f"qwk_{key}"] = report.quadratic_weighted_kappa
        if name == "true dynamics":
            continue
        right = np.array(pred) == y
        figures[f"cost_points_{key}"] = 100 * (truth_right.mean() - right.mean())
        costs = 100 * (truth_right[resamples].mean(1) - right[resamples].mean(1))
        figures[f"cost_points_{key}_ci95"] = np.percentile(costs, [2.5, 97.5]).tolist()
        figures[f"only_true_right_{key}"] = int((truth_right & ~right).sum())
        figures[f"only_{key}_right"] = int((right & ~truth_right).sum())
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    main()
