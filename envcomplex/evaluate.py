"""Stratified k-fold evaluation grouped by video: ComplexityNet against the baselines.

    python -m envcomplex.evaluate --data runs/toy-store --folds 5 --out runs/eval-toy [--ablations]

On the same folds it trains the network (and, with ``--ablations``, its camera-only and
dynamics-only variants; early stopping on a grouped split of each training part, or with
``--schedule cosine --val-fraction 0`` a fixed schedule on all of it) and fits
the baselines on each training part. It prints the paper's Table IV layout per fold and
pooled over folds, and mean ± std over folds of accuracy, macro recall and quadratic
weighted kappa; it writes ``report.json``, ``report.md``, one confusion-matrix PNG per
method and each fold's training run under ``fold-<k>/``. A rerun resumes: finished runs are
reused, interrupted ones go on from their checkpoints, failed ones (``skipped.csv``) are
retried, and other settings are refused (:class:`envcomplex.jobs.Job`; ``--fresh`` starts
over). ``--workers N`` trains N folds at a time in spawned processes
of ``threads / N`` torch threads each (small networks use two processes of one thread better
than one of two); the weights can then differ from a one-process run in the last digits, as
a thread count changes the order of float sums. ``--backend ray`` trains each as a Ray task
declaring those threads as CPUs (docs/cluster.md: the store and ``--out`` on shared disk).
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from envcomplex.baselines import FEATURE_NAMES, clip_features, make_baselines
from envcomplex.cli import ArgumentParser, at_least, run
from envcomplex.data.samples import SampleStore, SampleStoreError
from envcomplex.folds import grouped_stratified_folds
from envcomplex.io import atomic_write_json, atomic_write_text
from envcomplex.jobs import Job, start_over
from envcomplex.metrics import ClassificationReport, classification_report, plot_confusion
from envcomplex.model import ComplexityConfig
from envcomplex.parallel import Backend, add_backend_arguments, run_tasks
from envcomplex.train import (
    TrainConfig,
    add_train_arguments,
    class_weights,
    configs_from_args,
    fit,
    parse_with_store,
    predict_indices,
    validation_split,
)

NETWORK = "ComplexityNet"
ABLATIONS = {
    "both": NETWORK,
    "camera": f"{NETWORK} camera only",
    "dynamics": f"{NETWORK} dynamics only",
}
_METRICS = ("accuracy", "macro_recall", "quadratic_weighted_kappa")


def _mean_std(values: list[float]) -> tuple[float, float]:
    finite = [v for v in values if np.isfinite(v)]
    if not finite:
        return float("nan"), float("nan")
    return statistics.fmean(finite), statistics.pstdev(finite) if len(finite) > 1 else 0.0


def summarise(
    per_fold: dict[str, list[ClassificationReport]], pooled: dict[str, ClassificationReport]
) -> dict:
    """Mean and std over folds, and the pooled report, of every method."""
    out = {}
    for method, reports in per_fold.items():
        row = {}
        for metric in _METRICS:
            mean, std = _mean_std([getattr(r, metric) for r in reports])
            row[metric] = {"mean": mean, "std": std}
        out[method] = {"folds": row, "pooled": pooled[method].to_dict()}
    return out


def summary_markdown(summary: dict) -> str:
    """One row per method: accuracy, macro recall and kappa as mean ± std over folds."""
    lines = [
        "| method | accuracy (%) | macro recall (%) | quadratic weighted kappa |",
        "|---|---|---|---|",
    ]
    for method, entry in summary.items():
        f = entry["folds"]
        acc, rec, qwk = f["accuracy"], f["macro_recall"], f["quadratic_weighted_kappa"]
        lines.append(
            f"| {method} | {100 * acc['mean']:.2f} ± {100 * acc['std']:.2f} | "
            f"{100 * rec['mean']:.2f} ± {100 * rec['std']:.2f} | "
            f"{qwk['mean']:.3f} ± {qwk['std']:.3f} |"
        )
    return "\n".join(lines)


def _fit_task(task: tuple) -> str:
    """One training run as an executor's task (a spawned process or a Ray task), which
    writes its run folder; the main process then finds it finished there."""
    root, train_idx, val_idx, model_config, train_config, folder, resume, threads, init = task
    torch.set_num_threads(threads)
    fit(
        SampleStore(root),
        train_idx,
        val_idx,
        ComplexityConfig.from_dict(model_config),
        TrainConfig.from_dict(train_config),
        folder,
        resume=resume,
        progress=False,
        init=init,
    )
    return str(folder)


def _runs(store: SampleStore, args, out_dir: Path) -> tuple[list[tuple], list, list, tuple]:
    """The folds, their inner splits and every training run (name, train, val, config,
    folder) of ``args``, with the configs they share."""
    model_config, tc = configs_from_args(args, store)
    splits = grouped_stratified_folds(store.labels, store.groups, args.folds, tc.seed)
    variants = ["both", "camera", "dynamics"] if args.ablations else [model_config.branches]
    inner = [validation_split(store, tr, tc, tc.seed + k) for k, (tr, _) in enumerate(splits)]
    runs = [
        (
            f"fold-{k}/{variant}",
            tr[inner[k][0]],
            tr[inner[k][1]],
            replace(model_config, branches=variant),
            out_dir / f"fold-{k}" / variant,
        )
        for k, (tr, _) in enumerate(splits)
        for variant in variants
    ]
    return runs, splits, variants, (model_config, tc)


def settings(store: SampleStore, args) -> dict:
    """What shapes an evaluation's results: the store, the folds, the variants, the configs
    and the base weights (not the workers, threads or backend)."""
    model_config, tc = configs_from_args(args, store)
    return {
        "store": str(store.root.resolve()),
        "shards": store.shard_names,
        "samples": len(store),
        "folds": args.folds,
        "ablations": bool(args.ablations),
        "model_config": model_config.to_dict(),
        "train_config": asdict(tc),
        "init": None if getattr(args, "init", None) is None else str(args.init),
    }


def train_runs(job: Job, store: SampleStore, runs: list[tuple], args, tc: TrainConfig) -> int:
    """Train the ``runs`` the job has not finished, ``args.workers`` at a time on
    ``args.backend`` (one worker: in this process), resuming interrupted ones; a run that
    fails is listed in ``skipped.csv`` while the others go on. Returns the torch threads
    each run used."""
    workers = getattr(args, "workers", 1)
    threads = max(1, torch.get_num_threads() // workers)
    init = getattr(args, "init", None)
    pending = job.plan(runs, key=lambda r: r[0], done=lambda r: _finished(r[4]))
    tasks = [
        (str(store.root), t, v, c.to_dict(), asdict(tc), str(f), True, threads, init)
        for _, t, v, c, f in pending
    ]
    backend = Backend(
        getattr(args, "backend", "local"), workers, threads, getattr(args, "ray_address", None)
    )
    bar = job.progress(len(tasks), "training runs", "run")
    with contextlib.closing(run_tasks(_fit_task, tasks, backend)) as done:
        for task, _, error in done:
            if error is not None:
                name = Path(task[5]).relative_to(job.out).as_posix()
                job.fail(name, "error", error.strip().splitlines()[-1])
            bar.update(1)
    bar.close()
    return threads


def _finished(folder: Path) -> bool:
    """A training run that wrote its weights (an interrupted one resumes from its
    checkpoint instead)."""
    return (Path(folder) / "model.safetensors").is_file()


def evaluate(store: SampleStore, args: argparse.Namespace, job: Job) -> dict | None:
    """Train the folds' runs, then fit the baselines and write the report into ``job.out``;
    returns the report, or None when a run failed (listed in ``skipped.csv``)."""
    out_dir = job.out
    runs, splits, variants, (model_config, tc) = _runs(store, args, out_dir)
    n_classes = store.spec.n_classes
    features = clip_features(store)
    started = time.perf_counter()
    threads = train_runs(job, store, runs, args, tc)
    if job.failed():
        return None
    methods = [ABLATIONS[v] for v in variants] + [
        b.name for b in make_baselines(n_classes, tc.seed)
    ]
    per_fold: dict[str, list[ClassificationReport]] = {m: [] for m in methods}
    predictions: dict[str, np.ndarray] = {m: np.full(len(store), -1, np.int64) for m in methods}
    fold_info = []
    trained = {name: (t, v, c, f) for name, t, v, c, f in runs}
    for k, (train_idx, test_idx) in enumerate(tqdm(splits, desc="folds", unit="fold")):
        y_train, y_test = store.labels[train_idx], store.labels[test_idx]
        for variant in variants:
            t, v, c, folder = trained[f"fold-{k}/{variant}"]
            result = fit(  # the finished run, loaded
                store, t, v, c, tc, folder, resume=True, progress=False,
                init=getattr(args, "init", None),
            )  # fmt: skip
            predictions[ABLATIONS[variant]][test_idx] = predict_indices(
                result.model, store, test_idx
            ).argmax(1)
        weights = class_weights(y_train, n_classes, tc.class_weighting)[y_train]
        for baseline in make_baselines(n_classes, tc.seed):
            baseline.fit(features.values[train_idx], y_train, sample_weight=weights)
            predictions[baseline.name][test_idx] = baseline.predict(features.values[test_idx])
        for method in methods:
            per_fold[method].append(
                classification_report(y_test, predictions[method][test_idx], n_classes)
            )
        fold_info.append(
            {
                "fold": k,
                "train_samples": len(train_idx),
                "test_samples": len(test_idx),
                "test_videos": sorted(set(store.groups[test_idx].tolist())),
                "test_class_counts": np.bincount(y_test, minlength=n_classes).tolist(),
            }
        )
    pooled = {m: classification_report(store.labels, predictions[m], n_classes) for m in methods}
    summary = summarise(per_fold, pooled)
    report = {
        "store": str(store.root),
        "samples": len(store),
        "videos": len(set(store.groups.tolist())),
        "class_counts": np.bincount(store.labels, minlength=n_classes).tolist(),
        "dynamics_sources": store.dynamics_counts(),
        "folds": args.folds,
        "model_config": model_config.to_dict(),
        "train_config": asdict(tc),
        "features": list(FEATURE_NAMES),
        "box_counts_estimated_from_heat": features.n_estimated_boxes,
        "threads": threads,
        "workers": getattr(args, "workers", 1),
        "backend": getattr(args, "backend", "local"),
        "wall_s": time.perf_counter() - started,
        "summary": summary,
        "per_fold": {m: [r.to_dict() for r in reps] for m, reps in per_fold.items()},
        "fold_info": fold_info,
    }
    atomic_write_json(out_dir / "report.json", report)
    atomic_write_text(out_dir / "report.md", report_markdown(report, per_fold, pooled))
    for i, method in enumerate(methods):
        plot_confusion(
            pooled[method],
            out_dir / f"confusion_{i}_{method.replace(' ', '_')}.png",
            title=f"{method}, {args.folds} folds pooled",
        )
    return report


def report_markdown(report: dict, per_fold: dict, pooled: dict) -> str:
    """The whole report: summary table, then Table IV per fold and pooled for each method."""
    parts = [
        "# Grouped stratified k-fold evaluation",
        "",
        f"Store `{report['store']}`: {report['samples']} samples from {report['videos']} "
        f"videos, classes {report['class_counts']}; {report['folds']} folds grouped by video.",
        f"Dynamics sources: {report['dynamics_sources']} (`none`: the video had none; those "
        "samples get the training mean, as `predict` gives them).",
        f"Box counts estimated from heat maps for {report['box_counts_estimated_from_heat']} "
        "samples (the rest from `meta['n_boxes']`).",
        "",
        "## Summary (mean ± std over folds)",
        "",
        summary_markdown(report["summary"]),
    ]
    for method, reports in per_fold.items():
        parts += [
            "",
            f"## {method}",
            "",
            "Pooled over folds (rows predicted, columns true):",
            "",
            pooled[method].to_markdown(),
        ]
        for k, r in enumerate(reports):
            parts += ["", f"Fold {k}: accuracy {100 * r.accuracy:.2f} %", "", r.to_markdown()]
    return "\n".join(parts) + "\n"


def build_parser() -> argparse.ArgumentParser:
    """The ``evaluate`` command's arguments."""
    p = ArgumentParser(prog="python -m envcomplex.evaluate", description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, required=True, help="sample store folder")
    p.add_argument("--folds", type=at_least(2), default=5, help="number of folds")
    p.add_argument("--out", type=Path, default=Path("runs/evaluate"), help="output folder")
    p.add_argument(
        "--ablations",
        action="store_true",
        help="also train camera-only and dynamics-only networks on the same folds",
    )
    p.add_argument(
        "--fresh",
        action="store_true",
        help="start over: delete what --out holds and train every fold again (without it, "
        "a rerun resumes them, and other settings are refused)",
    )
    p.add_argument("--resume", action="store_true", help=argparse.SUPPRESS)  # the default
    p.add_argument(
        "--workers",
        type=at_least(1),
        default=1,
        help="training runs at a time, in spawned processes",
    )
    add_backend_arguments(p)
    add_train_arguments(p)
    return p


def _main(argv: list[str] | None) -> int:
    p = build_parser()
    args, store = parse_with_store(p, argv)
    try:
        Backend(args.backend, args.workers, 1, args.ray_address)
    except ValueError as e:
        p.error(str(e))
    if args.init and args.ablations:
        p.error("--init trains the weights' own branches: drop --ablations")
    try:
        recorded = settings(store, args)
    except (ValueError, FileNotFoundError) as e:
        p.error(str(e))
    try:
        store.verify()
    except SampleStoreError as e:
        p.error(str(e))
    if args.fresh:  # start over: the folds' runs and the report go
        start_over(args.out, "report.json")
    job = Job(
        args.out, "envcomplex.evaluate", recorded, fresh=args.fresh,
        remedy="use another --out, or --fresh to train every fold again",
    )  # fmt: skip
    print(f"dynamics: {store.describe_dynamics()}")
    report = evaluate(store, args, job)
    if report is None:
        failed = ", ".join(row.item for row in job.failed())
        print(f"error: training runs failed: {failed} (skipped.csv); rerun to retry them",
              file=sys.stderr)  # fmt: skip
        return job.finish()
    if report["box_counts_estimated_from_heat"]:
        print(
            f"note: {report['box_counts_estimated_from_heat']} samples had no meta['n_boxes']; "
            "their box counts are estimated from the heat maps"
        )
    print(Path(args.out, "report.md").read_text())
    print(f"wrote {args.out}")
    return job.finish()


def main(argv: list[str] | None = None) -> int:
    """``python -m envcomplex.evaluate``: 0 with the report written, 1 when a training run
    failed (listed in ``OUT/skipped.csv``; a rerun retries it), 2 for bad input."""
    return run(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())

__all__ = [
    "build_parser",
    "evaluate",
    "main",
    "report_markdown",
    "settings",
    "summarise",
    "summary_markdown",
    "train_runs",
]
