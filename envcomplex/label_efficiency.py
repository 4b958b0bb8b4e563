"""How many labelled segments a classifier of one's own takes: ``benchmarks.label_efficiency``.

    python -m benchmarks.label_efficiency --json docs/results/label_efficiency.json \\
        --plot docs/label_efficiency.png

Answered in the simulator, where labels are free, under a domain shift like a user's: a
*target domain* the shipped ``complexity-sim`` weights never saw, on three counts:

- **scenes**: merge and roundabout drives (``merge-v1``, ``roundabout-v1``), not the highway;
- **detector**: the compact simulator YOLO (``yolo``) on the videos' pixels, which misses far
  and small objects and sees some that are not there, not the oracle's boxes;
- **labeller**: a second labeller, the rubric at :data:`LABELLER_SCALE` times the shipped
  thresholds, who calls a scene complex sooner, so that its level shares differ from the
  shipped calibration's (Table II) as another group of people would read the scale.

Its steps, each a job of its own that a rerun resumes (:mod:`envcomplex.jobs`):

1. ``make_dataset`` drives a *pool* of target videos (what a campaign would label) and a
   held-out *test* set of other videos (seeds apart), both under ``OUT/work``;
2. the second labeller labels both (``labels-second.csv``); ``prepare`` makes their stores;
3. the shipped classifier predicts the pool, and the labelling app's order
   (:func:`envcomplex.labels.segments.volunteer_order`, the entropy that ``labels serve
   --predict`` uses) ranks its segments most uncertain first;
4. one training per (method, N, seed): the first N segments of the method's order, trained
   by :func:`recipes` (from scratch, or as ``train --init complexity-sim``) and scored on the test
   set; each is a task of ``--backend`` (``--workers`` at a time) and a file
   ``OUT/results/<key>.json`` when done; a killed training resumes from its checkpoint;
5. the curves (macro recall, accuracy, QWK against N, intervals over seeds and test videos),
   the headline counts (segments to 90 % and 95 % of the all-labels score, and as labelling
   time) and the goal, in ``--json`` and ``--plot``.

N = 0 is the shipped classifier as it is. What it is not: a real campaign. The simulated
labeller is consistent, a person is not; docs/own-classifier.md says how to measure the curve
on one's own first few hundred labels.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import shutil
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from envcomplex.cli import ArgumentParser, UsageError, at_least, run
from envcomplex.io import atomic_write_json, atomic_write_text
from envcomplex.jobs import Job, start_over
from envcomplex.parallel import Backend, add_backend_arguments, run_tasks

# The second labeller: the rubric's shipped thresholds times this (< 1: complex sooner).
LABELLER_SCALE = 0.8
METHODS = ("scratch", "init", "init-uncertainty")  # what each curve is
METRICS = ("macro_recall", "accuracy", "quadratic_weighted_kappa")
SECONDS_PER_SEGMENT = 10.0  # one person: a 4 s segment watched, a level keyed, the next loaded
FRACTIONS = (0.9, 0.95)  # of the all-labels score
SHIPPED = "complexity-sim"


def recipes() -> dict[str, Any]:
    """How each kind of training goes (:class:`envcomplex.train.TrainConfig`, its seed set
    per training). From scratch: the shipped classifier's recipe (weights.md), at least 300
    steps however few the segments. From its weights: what ``train --init`` does where its
    flags are left unset (:data:`envcomplex.train.FINE_TUNE`), so that the benchmark measures
    the command a campaign runs."""
    from envcomplex.train import FINE_TUNE, TrainConfig

    scratch = TrainConfig(epochs=24, schedule="cosine", val_fraction=0.0, ema=0.995,
                          mirror=0.5, min_steps=300)  # fmt: skip
    return {"scratch": scratch, "init": TrainConfig(**FINE_TUNE)}


@dataclass(frozen=True)
class Preset:
    """The target domain and the grid of one run of the benchmark."""

    pool_videos: int
    test_videos: int
    sizes: tuple[int, ...]  # N labelled segments, besides 0 and all
    seeds: int
    detector: str = "yolo"
    envs: str = "merge-v1,roundabout-v1"
    pool_seed: int = 2_000_000
    test_seed: int = 3_000_000
    seconds: float = 40.0
    min_test_segments: int = 1000
    # TrainConfig overrides of each kind of training (tests' tiny runs)
    recipe_overrides: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = ()

    def recipes(self) -> dict[str, Any]:
        """Each kind's TrainConfig: :func:`recipes` with this preset's overrides."""
        out = recipes()
        for kind, overrides in self.recipe_overrides:
            out[kind] = replace(out[kind], **dict(overrides))
        return out


PRESETS = {
    "default": Preset(
        pool_videos=360, test_videos=190, sizes=(50, 100, 200, 400, 800, 1600), seeds=3
    ),
    # a few minutes: the same steps on a handful of videos and the oracle's boxes, for a look
    "quick": Preset(
        pool_videos=4,
        test_videos=3,
        sizes=(8, 16),
        seeds=2,
        detector="labels",
        seconds=20.0,
        min_test_segments=1,
        recipe_overrides=(
            ("scratch", (("epochs", 2), ("min_steps", 4))),
            ("init", (("epochs", 2), ("min_steps", 4))),
        ),
    ),  # fmt: skip
}


class Point(NamedTuple):
    """One training: a task of the backend (it pickles)."""

    key: str  # its name, and the name of its result file
    method: str
    n: int  # labelled segments; the pool's size for "all"
    seed: int
    subset: tuple[int, ...]  # pool store indices, sorted
    subset_sha: str  # of the segment ids, so that a result of another pool is refused
    pool: str  # the stores
    test: str
    folder: str  # the training's checkpoint folder
    config: Any  # its TrainConfig
    init: str | None


# -- the target data ---------------------------------------------------------------------------


def second_labeller_thresholds() -> tuple[float, ...]:
    from envcomplex.sim.rubric import DEFAULT_THRESHOLDS

    return tuple(LABELLER_SCALE * t for t in DEFAULT_THRESHOLDS)


def make_target(work: Path, preset: Preset, workers: int, backend: str) -> dict[str, Path]:
    """The pool's and the test set's datasets, second labels and stores under ``work``
    (each step resumes what it finds); returns the two stores."""
    from envcomplex import prepare
    from envcomplex.sim import make_dataset

    stores = {}
    for part, videos, seed in (
        ("test", preset.test_videos, preset.test_seed),
        ("pool", preset.pool_videos, preset.pool_seed),
    ):
        data, store = work / f"target-{part}", work / f"store-{part}"
        print(f"target {part}: {videos} videos of {preset.envs} (seed {seed} on) in {data}")
        argv = ["--videos", str(videos), "--out", str(data), "--envs", preset.envs,
                "--seed", str(seed), "--seconds", f"{preset.seconds:g}", "--workers",
                str(workers), "--backend", backend]  # fmt: skip
        make_dataset._main(argv)  # its bad input: its own UsageError, one line
        labels = write_second_labels(data)
        argv = ["--bdd-root", str(data), "--labels", str(labels), "--detector",
                preset.detector, "--out", str(store), "--workers", str(workers)]  # fmt: skip
        prepare._main(argv)
        stores[part] = store
    return stores


def write_second_labels(data: Path) -> Path:
    """``data/labels-second.csv``: the second labeller's level of every segment that
    ``make_dataset`` scored (the same rows as its ``labels.csv``)."""
    from envcomplex.sim.make_dataset import labels_csv

    records = [json.loads(p.read_text()) for p in sorted((data / "scores").glob("*.json"))]
    text, _ = labels_csv(records, second_labeller_thresholds())
    return atomic_write_text(data / "labels-second.csv", text)


# -- the orders --------------------------------------------------------------------------------


def segment_ids(store: Any) -> list[str]:
    from envcomplex.labels.segments import segment_id

    metas = (store.meta(k) for k in range(len(store)))
    return [segment_id(m["video"], m["start_s"]) for m in metas]


def order(method: str, ids: Sequence[str], seed: int, entropy: Mapping[str, float]) -> list[str]:
    """The segments in the order a campaign labels them: the app's order for one lead
    (``volunteer_order`` with no shared segments), most uncertain first for
    ``init-uncertainty``, else its random order."""
    from envcomplex.labels.segments import volunteer_order

    uncertainty = entropy if method.endswith("uncertainty") else None
    return volunteer_order(list(ids), "lead", seed, 0.0, uncertainty)


def shipped_entropy(pool: Any, ids: Sequence[str]) -> dict[str, float]:
    """The entropy of the shipped classifier's prediction of each pool segment, the score
    ``labels serve --predict`` orders by."""
    import torch

    from envcomplex.labels.segments import entropy
    from envcomplex.model import ComplexityNet
    from envcomplex.train import predict_indices

    torch.set_num_threads(1)
    probs = predict_indices(ComplexityNet.from_pretrained(SHIPPED), pool, np.arange(len(pool)))
    return dict(zip(ids, entropy(probs).tolist()))


def plan_points(preset: Preset, stores: Mapping[str, Path], work: Path) -> list[Point]:
    """Every training of the grid; the all-labels trainings are one per (recipe, seed),
    whatever the order (the same segments)."""
    from envcomplex.data.samples import SampleStore

    pool = SampleStore(stores["pool"])
    ids = segment_ids(pool)
    entropy = shipped_entropy(pool, ids)
    index = {sid: k for k, sid in enumerate(ids)}
    configs = preset.recipes()
    sizes = [n for n in preset.sizes if n < len(ids)] + [len(ids)]
    points = []
    for seed in range(preset.seeds):  # a seed's curves whole before the next seed's
        for method in reversed(METHODS):  # the cheap --init points first, from scratch last
            ranked = order(method, ids, seed, entropy)
            kind = _kind(method)
            for n in sizes:
                every = n == len(ids)
                if every and method == "init-uncertainty":
                    continue  # the same segments, so the same training, as init's
                key = f"{kind}-all-seed{seed}" if every else f"{method}-n{n}-seed{seed}"
                chosen = ranked[:n]
                sha = hashlib.sha256("\n".join(sorted(chosen)).encode()).hexdigest()[:16]
                points.append(
                    Point(key, method, n, seed, tuple(sorted(index[s] for s in chosen)), sha,
                          str(stores["pool"]), str(stores["test"]),
                          str(work / "trainings" / key), replace(configs[kind], seed=seed),
                          None if kind == "scratch" else SHIPPED)
                )  # fmt: skip
    return points


# -- one training ------------------------------------------------------------------------------


def train_point(point: Point) -> dict[str, Any]:
    """Train ``point`` and score it on the test store: its figures and test predictions."""
    import torch

    from envcomplex.data.samples import SampleStore
    from envcomplex.model import pretrained_path
    from envcomplex.train import (
        fit,
        init_config,
        model_config_for,
        model_overrides,
        predict_indices,
    )

    torch.set_num_threads(1)
    pool, test = SampleStore(point.pool), SampleStore(point.test)
    if point.init is None:
        shipped_config = pretrained_path(SHIPPED).with_suffix(".json")
        model_config = model_config_for(pool, **model_overrides(shipped_config))
    else:
        model_config = init_config(point.init, pool)
    start = time.perf_counter()
    result = fit(pool, np.array(point.subset), np.zeros(0, np.int64), model_config,
                 point.config, point.folder, resume=True, progress=False, init=point.init)  # fmt: skip
    train_s = time.perf_counter() - start
    predicted = predict_indices(result.model, test, np.arange(len(test))).argmax(1)
    return {
        **score(test.labels, predicted),
        "key": point.key,
        "method": point.method,
        "n": point.n,
        "seed": point.seed,
        "subset_sha": point.subset_sha,
        "levels": np.bincount(pool.labels[list(point.subset)], minlength=5).tolist(),
        "train_config": asdict(point.config),
        "repeats": point.config.repeats_for(point.n),
        "train_s": train_s,
        "predicted": predicted.tolist(),
    }


def score(labels: np.ndarray, predicted: np.ndarray) -> dict[str, float]:
    from envcomplex.metrics import classification_report

    report = classification_report(labels, predicted)
    return {m: float(getattr(report, m)) for m in METRICS}


# -- the figures -------------------------------------------------------------------------------


def intervals(
    predictions: Sequence[np.ndarray], labels: np.ndarray, groups: np.ndarray,
    n_boot: int = 1000, seed: int = 0,
) -> dict[str, dict[str, float]]:  # fmt: skip
    """For each of :data:`METRICS`, the mean over seeds and its 95 % interval, from one
    bootstrap that resamples the seeds and the test videos (a video's segments together);
    every metric is read off the same draws."""
    from envcomplex.metrics import classification_report

    def values(pred: np.ndarray, rows: np.ndarray) -> list[float]:
        report = classification_report(labels[rows], pred[rows])
        return [float(getattr(report, m)) for m in METRICS]

    every = np.arange(len(labels))
    means = np.mean([values(p, every) for p in predictions], axis=0)
    videos = np.unique(groups)
    rows_of = [np.flatnonzero(groups == v) for v in videos]
    rng = np.random.default_rng(seed)
    draws = np.empty((n_boot, len(METRICS)))
    for b in range(n_boot):
        rows = np.concatenate([rows_of[k] for k in rng.integers(0, len(videos), len(videos))])
        picked = rng.integers(0, len(predictions), len(predictions))
        draws[b] = np.mean([values(predictions[k], rows) for k in picked], axis=0)
    low, high = np.quantile(draws, [0.025, 0.975], axis=0)
    return {
        m: {"mean": float(means[j]), "ci_low": float(low[j]), "ci_high": float(high[j]),
            "n_seeds": len(predictions)}
        for j, m in enumerate(METRICS)
    }  # fmt: skip


def _kind(method: str) -> str:
    """The training a way's points come from: ``scratch`` or ``init`` (both ``--init`` ways)."""
    return "scratch" if method == "scratch" else "init"


def curves(
    results: Sequence[Mapping[str, Any]], shipped: np.ndarray, labels: np.ndarray,
    groups: np.ndarray, pool_size: int, n_boot: int,
) -> dict[str, Any]:  # fmt: skip
    """``{method: {metric: [{n, mean, ci_low, ci_high, n_seeds}, ...]}}``, N = 0 (the
    shipped classifier) first and the all-labels point last (the one training of both
    ``--init`` ways)."""
    out: dict[str, Any] = {}
    for method in METHODS:
        by_n: dict[int, list[np.ndarray]] = {0: [shipped]}
        for r in results:
            every = r["n"] == pool_size and _kind(r["method"]) == _kind(method)
            if r["method"] == method or every:
                by_n.setdefault(r["n"], []).append(np.asarray(r["predicted"]))
        stats = {n: intervals(p, labels, groups, n_boot) for n, p in sorted(by_n.items())}
        out[method] = {m: [{"n": n, **s[m]} for n, s in stats.items()] for m in METRICS}
    return out


def needed(points: Sequence[Mapping[str, Any]], target: float) -> dict[str, Any]:
    """The fewest segments of the grid whose mean reaches ``target``, and a log-linear
    reading between the grid's points (None: not reached)."""
    for k, p in enumerate(points):
        if p["mean"] >= target:
            if k == 0 or p["n"] == 0 or points[k - 1]["n"] == 0:
                return {"grid": p["n"], "interpolated": float(p["n"])}
            a, b = points[k - 1], p
            t = (target - a["mean"]) / (b["mean"] - a["mean"])
            log_n = math.log(a["n"]) + t * (math.log(b["n"]) - math.log(a["n"]))
            return {"grid": p["n"], "interpolated": math.exp(log_n)}
    return {"grid": None, "interpolated": None}


def headline(by_method: Mapping[str, Any], seconds_per_segment: float) -> dict[str, Any]:
    """For each metric: the all-labels score (the best method's mean with every pool
    label), and the segments and labelling hours each method needs to reach each fraction
    of it; and the goal."""
    out: dict[str, Any] = {}
    for metric in METRICS:
        best = max(by_method[m][metric][-1]["mean"] for m in METHODS)
        rows = {}
        for method in METHODS:
            points = by_method[method][metric]
            if method == "scratch":  # N = 0 is the shipped classifier, not one from scratch
                points = [q for q in points if q["n"] > 0]
            rows[method] = {}
            for f in FRACTIONS:
                need = needed(points, f * best)
                hours = None if need["grid"] is None else need["grid"] * seconds_per_segment / 3600
                rows[method][f"{f:g}"] = {**need, "labelling_hours": hours}
        out[metric] = {"all_labels": best, "methods": rows}
    recall = out["macro_recall"]["methods"]
    ours, scratch = recall["init-uncertainty"]["0.9"]["grid"], recall["scratch"]["0.9"]["grid"]
    out["goal"] = {
        "text": "init-uncertainty reaches 90 % of the all-labels macro recall from at most 400 "
        "segments, with at most a fifth of the segments random order from scratch needs",
        "segments": ours,
        "scratch_segments": scratch,
        "met": ours is not None and ours <= 400 and (scratch is None or 5 * ours <= scratch),
    }
    return out


def plot(figures: Mapping[str, Any], path: Path) -> Path:
    """The three curves of each metric against N (log axis; N = 0, the shipped classifier,
    at the left; all the pool's labels at the right, a grid step past the largest N below),
    with their intervals."""
    from envcomplex.plotting import pyplot, save_png

    by_method, pool_size = figures["curves"], figures["pool_segments"]
    sizes = sorted({p["n"] for m in METHODS for p in by_method[m]["accuracy"] if p["n"]})
    at_zero = sizes[0] / 2 if sizes else 1.0  # where N = 0 is drawn on the log axis
    # and all labels one grid step right of the largest N below it, apart from that N's label
    at_all = 2 * sizes[-2] if len(sizes) > 1 and sizes[-1] == pool_size else pool_size
    position = {0: at_zero, **{n: n for n in sizes}, pool_size: at_all}
    plt = pyplot()
    fig, axes = plt.subplots(1, len(METRICS), figsize=(4.6 * len(METRICS), 3.6), dpi=110)
    names = {"scratch": "from scratch, random order", "init": "--init, random order",
             "init-uncertainty": "--init, uncertainty order"}  # fmt: skip
    for ax, metric in zip(axes, METRICS):
        for dodge, method in zip((0.94, 1.0, 1.06), METHODS):  # apart, to see each interval
            points = by_method[method][metric]
            x = [position[p["n"]] * dodge for p in points]
            y = [p["mean"] for p in points]
            err = [
                [p["mean"] - p["ci_low"] for p in points],
                [p["ci_high"] - p["mean"] for p in points],
            ]
            ax.errorbar(x, y, yerr=err, capsize=3, marker="o", ms=3, label=names[method])
        ax.set_xscale("log")
        ax.set_xticks(
            [position[n] for n in (0, *sizes)],
            ["0", *[f"all\n({n})" if n == pool_size else str(n) for n in sizes]],
        )
        ax.minorticks_off()
        ax.tick_params(axis="x", labelsize=7)
        ax.set_title(metric.replace("_", " "))
        ax.set_xlabel("labelled target segments")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    preset = figures["preset"]
    seeds = max(p["n_seeds"] for m in METHODS for p in by_method[m]["accuracy"] if p["n"])
    fig.suptitle(
        f"Target domain: {preset['envs']}, {preset['detector']} boxes, a second labeller "
        f"(up to {seeds} of {preset['seeds']} seeds; 95 % intervals over seeds and test "
        "videos)", fontsize=9,
    )  # fmt: skip
    fig.tight_layout()
    return save_png(fig, path)


# -- the command -------------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="python -m benchmarks.label_efficiency", description=__doc__.splitlines()[0]
    )
    p.add_argument("--preset", default="default", help=f"one of {', '.join(PRESETS)}")
    p.add_argument("--seeds", type=at_least(1), default=None, help="seeds (unset: the preset's)")
    p.add_argument("--out", type=Path, default=Path("runs/label_efficiency"),
                   help="folder of the job: results/ (small), work/ (data, stores, trainings)")  # fmt: skip
    p.add_argument("--json", type=Path, default=None, help="write the figures here")
    p.add_argument("--plot", type=Path, default=None, help="write the curves as a PNG here")
    p.add_argument("--boot", type=at_least(100), default=1000, help="bootstrap replicates")
    p.add_argument("--workers", type=at_least(1), default=2, help="trainings at a time")
    add_backend_arguments(p)
    p.add_argument("--fresh", action="store_true", help="start over: delete --out (made by this)")
    p.add_argument("--report-only", action="store_true",
                   help="train nothing: the figures of the trainings finished so far")  # fmt: skip
    return p


def _load_result(path: Path, point: Point) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    result = json.loads(path.read_text())
    if result.get("subset_sha") != point.subset_sha:
        raise UsageError(
            f"{path} was trained on other segments than this pool's first {point.n}; "
            "use another --out, or --fresh"
        )
    return result


def _train(job: Job, points: list[Point], backend: Backend, out: Path) -> dict[str, Any]:
    """Every point not done before, ``backend.workers`` at a time; each result saved as it
    comes; the results of all."""
    results = {}
    for p in points:
        done = _load_result(out / "results" / f"{p.key}.json", p)
        if done is not None:
            results[p.key] = done
    todo = job.plan(points, key=lambda p: p.key, done=lambda p: p.key in results)
    print(f"{len(points)} trainings: {len(points) - len(todo)} done before, {len(todo)} to do")
    bar = job.progress(len(todo), "training", "run", disable=not todo)
    for point, result, error in run_tasks(train_point, todo, backend):
        bar.update(1)
        if error is not None:
            job.fail(point.key, "error", error.strip().splitlines()[-1])
            bar.write(f"{point.key} failed: {error.strip().splitlines()[-1]}")
            continue
        atomic_write_json(out / "results" / f"{point.key}.json", result)
        shutil.rmtree(Path(point.folder) / "checkpoint", ignore_errors=True)
        results[point.key] = result
    bar.close()
    return results


def _main(argv: list[str] | None) -> int:
    from envcomplex.data.samples import SampleStore

    args = _parser().parse_args(argv)
    if args.preset not in PRESETS:
        raise UsageError(f"--preset must be one of {sorted(PRESETS)}, got {args.preset!r}")
    preset = PRESETS[args.preset]
    preset = replace(preset, seeds=args.seeds or preset.seeds)
    try:
        backend = Backend(args.backend, args.workers, 1, args.ray_address)
    except ValueError as e:
        raise UsageError(str(e)) from None
    if args.fresh and args.report_only:
        raise UsageError("--fresh and --report-only: one trains everything again, one nothing")
    if args.fresh:
        start_over(args.out)
    settings = {k: v for k, v in asdict(preset).items() if k not in ("seeds", "recipe_overrides")}
    settings["recipes"] = {k: asdict(v) for k, v in preset.recipes().items()}
    settings["labeller_thresholds"] = list(second_labeller_thresholds())
    job = Job(args.out, "benchmarks.label_efficiency", json.loads(json.dumps(settings)),
              remedy="use another --out, or --fresh")  # fmt: skip
    start = time.perf_counter()
    stores = make_target(args.out / "work", preset, args.workers, args.backend)
    test = SampleStore(stores["test"])
    if len(test) < preset.min_test_segments:
        raise UsageError(f"the test set holds {len(test)} segments, fewer than "
                         f"{preset.min_test_segments}: more --test videos")  # fmt: skip
    points = plan_points(preset, stores, args.out / "work")
    if args.report_only:
        results = {p.key: r for p in points
                   if (r := _load_result(args.out / "results" / f"{p.key}.json", p))}  # fmt: skip
    else:
        results = _train(job, points, backend, args.out)
    figures = summarise(preset, stores, list(results.values()), len(points), args.boot)
    if not args.report_only:  # this run's, resumed work left out; a report alone has none
        figures["wall_s"] = time.perf_counter() - start
    drives = [json.loads(f.read_text())["seconds"]
              for f in (args.out / "work").glob("target-*/scores/*.json")]  # fmt: skip
    figures["drive_cpu_hours"] = sum(drives) / 3600  # make_dataset's, every video's
    figures["command"] = "python -m benchmarks.label_efficiency " + " ".join(
        sys.argv[1:] if argv is None else argv
    )
    print_figures(figures)
    if args.json is not None:
        atomic_write_json(args.json, figures)
        print(f"wrote {args.json}")
    if args.plot is not None and "curves" in figures:
        print(f"wrote {plot(figures, args.plot)}")
    return job.finish()


def summarise(
    preset: Preset, stores: Mapping[str, Path], results: list[dict[str, Any]], planned: int,
    n_boot: int,
) -> dict[str, Any]:  # fmt: skip
    """The figures: the target data, the curves, the headline, the cost."""
    import torch

    from envcomplex.data.samples import SampleStore
    from envcomplex.model import ComplexityNet
    from envcomplex.train import predict_indices

    torch.set_num_threads(1)
    pool, test = SampleStore(stores["pool"]), SampleStore(stores["test"])
    shipped = predict_indices(ComplexityNet.from_pretrained(SHIPPED), test, np.arange(len(test)))
    figures: dict[str, Any] = {
        "preset": {k: v for k, v in asdict(preset).items() if k != "recipe_overrides"},
        "recipes": {k: asdict(v) for k, v in preset.recipes().items()},
        "labeller_scale": LABELLER_SCALE,
        "labeller_thresholds": list(second_labeller_thresholds()),
        "pool_segments": len(pool),
        "pool_videos": len(set(pool.groups.tolist())),
        "pool_levels": np.bincount(pool.labels, minlength=5).tolist(),
        "test_segments": len(test),
        "test_videos": len(set(test.groups.tolist())),
        "test_levels": np.bincount(test.labels, minlength=5).tolist(),
        "seconds_per_segment": SECONDS_PER_SEGMENT,
        "trainings_planned": planned,
        "trainings_done": len(results),
        "complete": len(results) == planned,
        "train_cpu_hours": sum(r["train_s"] for r in results) / 3600,
        "results": [{k: v for k, v in r.items() if k != "predicted"} for r in results],
    }
    if results:  # the points trained so far (each with its seeds)
        by_method = curves(results, shipped.argmax(1), test.labels, test.groups, len(pool), n_boot)
        figures["curves"] = by_method
        if all(by_method[m]["accuracy"][-1]["n"] == len(pool) for m in METHODS):
            figures["headline"] = headline(by_method, SECONDS_PER_SEGMENT)
    return figures


def print_figures(figures: Mapping[str, Any]) -> None:
    print(f"pool {figures['pool_segments']} segments ({figures['pool_videos']} videos), levels "
          f"{figures['pool_levels']}; test {figures['test_segments']} segments "
          f"({figures['test_videos']} videos), levels {figures['test_levels']}")  # fmt: skip
    print(f"trainings {figures['trainings_done']} of {figures['trainings_planned']}, "
          f"{figures['train_cpu_hours']:.2f} CPU-hours")  # fmt: skip
    if not figures["complete"]:
        print("not every training is done: the figures are of those done (rerun to resume)")
    if "headline" not in figures:
        return
    for metric in METRICS:
        head = figures["headline"][metric]
        print(f"\n{metric}: all labels {head['all_labels']:.3f}")
        for method in METHODS:
            cells = [f"{p['n']}: {p['mean']:.3f} [{p['ci_low']:.3f}, {p['ci_high']:.3f}]"
                     for p in figures["curves"][method][metric]]  # fmt: skip
            print(f"  {method:<17} " + "  ".join(cells))
        for method, need in head["methods"].items():
            reached = [f"{f}: {v['grid']}" for f, v in need.items()]
            print(f"  {method:<17} segments to reach " + ", ".join(reached))
    goal = figures["headline"]["goal"]
    print(f"\ngoal ({goal['text']}): {'met' if goal['met'] else 'not met'} "
          f"({goal['segments']} vs {goal['scratch_segments']} from scratch)")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """The command: 0 when every training is done, 1 when some failed (``skipped.csv``), 2
    after one ``error:`` line for bad input."""
    return run(_main, argv)


__all__ = [
    "FRACTIONS",
    "LABELLER_SCALE",
    "METHODS",
    "METRICS",
    "PRESETS",
    "Point",
    "Preset",
    "recipes",
    "curves",
    "headline",
    "intervals",
    "main",
    "make_target",
    "needed",
    "order",
    "plan_points",
    "second_labeller_thresholds",
    "train_point",
    "write_second_labels",
]
