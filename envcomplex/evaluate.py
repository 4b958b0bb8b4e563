"""Stratified k-fold evaluation grouped by video: ComplexityNet against the baselines.

    python -m envcomplex.evaluate --data runs/toy-store --folds 5 --out runs/eval-toy [--ablations]

On the same folds it trains the network (and, with ``--ablations``, its camera-only and
dynamics-only variants; early stopping on a grouped split of each training part, or with
``--schedule cosine --val-fraction 0`` a fixed schedule on all of it) and fits
the baselines on each training part. It prints the paper's Table IV layout per fold and
pooled over folds, and mean ± std over folds of accuracy, macro recall and quadratic
weighted kappa; it writes ``report.json``, ``report.md``, one confusion-matrix PNG per
method and each fold's training run under ``fold-<k>/``. ``--resume`` reuses the folds'
finished or interrupted runs. ``--workers N`` trains N folds at a time in spawned processes
of ``threads / N`` torch threads each (small networks use two processes of one thread better
than one of two); the weights can then differ from a one-process run in the last digits, as
a thread count changes the order of float sums. ``--backend ray`` trains each as a Ray task
declaring those threads as CPUs (docs/cluster.md: the store and ``--out`` on shared disk).
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from envcomplex.baselines import FEATURE_NAMES, clip_features, make_baselines
from envcomplex.cli import ArgumentParser, at_least, make_out_dir, run
from envcomplex.data.samples import SampleStore, SampleStoreError
from envcomplex.folds import grouped_stratified_folds
from envcomplex.io import atomic_write_json, atomic_write_text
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


def _train_in_workers(store: SampleStore, runs: list[tuple], args, tc: TrainConfig) -> int:
    """Train ``runs`` (train, val, config, folder) ``args.workers`` at a time, on
    ``args.backend``; returns the torch threads each used.

    Raises:
        FileExistsError: a run's folder holds a checkpoint and ``--resume`` is not given.
        RuntimeError: runs failed (each is named, after the others finished).
    """
    threads = max(1, torch.get_num_threads() // args.workers)
    init = getattr(args, "init", None)
    for *_, folder in runs:  # refused before any work starts, as fit() would refuse it
        ckpt = Path(folder) / "checkpoint"
        if not args.resume and (ckpt / "state.json").exists():
            raise FileExistsError(f"{ckpt} holds a checkpoint: pass --resume, or another --out")
    tasks = [
        (str(store.root), t, v, c.to_dict(), asdict(tc), str(f), args.resume, threads, init)
        for t, v, c, f in runs
    ]
    backend = Backend(
        getattr(args, "backend", "local"), args.workers, threads, getattr(args, "ray_address", None)
    )
    failed = []
    done = run_tasks(_fit_task, tasks, backend)
    for task, _, error in tqdm(done, total=len(tasks), desc="training runs", unit="run"):
        if error is not None:
            failed.append(f"{task[5]}: {error.strip().splitlines()[-1]}")
    if failed:
        raise RuntimeError(f"{len(failed)} training run(s) failed: " + "; ".join(failed))
    return threads


def evaluate(
    store: SampleStore,
    args: argparse.Namespace,
    out_dir: Path,
) -> dict:
    """Run the folds; returns the report written to ``out_dir/report.json``."""
    model_config, tc = configs_from_args(args, store)
    n_classes = store.spec.n_classes
    splits = grouped_stratified_folds(store.labels, store.groups, args.folds, tc.seed)
    features = clip_features(store)
    variants = ["both", "camera", "dynamics"] if args.ablations else [model_config.branches]
    inner = [validation_split(store, tr, tc, tc.seed + k) for k, (tr, _) in enumerate(splits)]
    workers = getattr(args, "workers", 1)
    in_tasks = workers > 1 or getattr(args, "backend", "local") == "ray"
    threads = torch.get_num_threads()
    started = time.perf_counter()
    if in_tasks:
        runs = [
            (
                tr[inner[k][0]],
                tr[inner[k][1]],
                replace(model_config, branches=variant),
                out_dir / f"fold-{k}" / variant,
            )
            for k, (tr, _) in enumerate(splits)
            for variant in variants
        ]
        threads = _train_in_workers(store, runs, args, tc)
    methods = [ABLATIONS[v] for v in variants] + [
        b.name for b in make_baselines(n_classes, tc.seed)
    ]
    per_fold: dict[str, list[ClassificationReport]] = {m: [] for m in methods}
    predictions: dict[str, np.ndarray] = {m: np.full(len(store), -1, np.int64) for m in methods}
    fold_info = []
    for k, (train_idx, test_idx) in enumerate(tqdm(splits, desc="folds", unit="fold")):
        y_train, y_test = store.labels[train_idx], store.labels[test_idx]
        inner_train, inner_val = inner[k]
        fold_dir = out_dir / f"fold-{k}"
        for variant in variants:
            result = fit(  # trained in tasks: loads the finished run
                store,
                train_idx[inner_train],
                train_idx[inner_val],
                replace(model_config, branches=variant),
                tc,
                fold_dir / variant,
                resume=args.resume or in_tasks,
                progress=not in_tasks,
                init=getattr(args, "init", None),
            )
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
        "workers": workers,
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
    p.add_argument("--resume", action="store_true", help="reuse the folds' runs in --out")
    p.add_argument(
        "--workers",
        type=at_least(1),
        default=1,
        help="training runs at a time, in spawned processes",
    )
    add_backend_arguments(p)
    add_train_arguments(p)
    return p


def main(argv: list[str] | None = None) -> dict:
    p = build_parser()
    args, store = parse_with_store(p, argv)
    try:
        Backend(args.backend, args.workers, 1, args.ray_address)
    except ValueError as e:
        p.error(str(e))
    if args.init and args.ablations:
        p.error("--init trains the weights' own branches: drop --ablations")
    try:
        configs_from_args(args, store)
    except (ValueError, FileNotFoundError) as e:
        p.error(str(e))
    try:
        store.verify()
    except SampleStoreError as e:
        p.error(str(e))
    make_out_dir(args.out)
    print(f"dynamics: {store.describe_dynamics()}")
    report = evaluate(store, args, args.out)
    if report["box_counts_estimated_from_heat"]:
        print(
            f"note: {report['box_counts_estimated_from_heat']} samples had no meta['n_boxes']; "
            "their box counts are estimated from the heat maps"
        )
    print(Path(args.out, "report.md").read_text())
    print(f"wrote {args.out}")
    return report


if __name__ == "__main__":
    raise SystemExit(run(main))

__all__ = ["build_parser", "evaluate", "main", "report_markdown", "summarise", "summary_markdown"]
