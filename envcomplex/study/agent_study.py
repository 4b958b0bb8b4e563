"""The agent study across its settings: one figure and one JSON of every setting's answer.

    python -m benchmarks.agent_study docs/study/vehicles-5 docs/study/vehicles-2 \\
        --png docs/study/study.png --json docs/study/study.json --md docs/study/study.md

Each folder is a ``benchmarks.compare_agents --out`` folder whose ``summary.json`` has been
written (when its runs finished, or by ``--report-only`` while they are under way). The
figure shows, per setting, each variant's crash rate and mean speed with their 95 %
intervals and its paired difference against ``baseline``; the JSON gathers those figures
with the runs finished and the CPU-hours they took, and, for runs that kept their best
policy (``--agent select_every``), their last policy's figures beside it (docs/agents.md).
The markdown holds the table and the sentence of statistical power that README and
docs/agents.md show, and, for a setting that ran the ``noise`` control, the informative
variants' paired differences against it, built from that JSON (tests/test_docs.py checks
the pages against it).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from envcomplex.cli import ArgumentParser, UsageError, run
from envcomplex.io import atomic_write_json, atomic_write_text
from envcomplex.plotting import pyplot, save_png
from envcomplex.study.report import format_interval, git_commit
from envcomplex.study.summary import detectable_crash_rate_range

METRICS = {"crash_rate": "crash rate", "speed": "mean speed [m/s]"}


def setting_label(summary: dict[str, Any]) -> str:
    """What sets one folder's runs apart (:meth:`envs.options.EnvOptions.label`): the
    vehicles in the agent's observation, and the reward where it is not highway-env's."""
    from envs.options import EnvOptions

    return EnvOptions.from_settings(summary["settings"]).label()


def load_setting(folder: Path) -> dict[str, Any]:
    """The figures of one ``compare_agents`` folder (a bad one: a UsageError naming the file)."""
    path = folder / "summary.json"
    if not path.is_file():
        raise UsageError(
            f"{path}: no such file; run compare_agents (or it with --report-only) first"
        )
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
        return {
            "folder": str(folder),
            "setting": setting_label(summary),
            "command": summary["command"],
            "git_commit": summary["git_commit"],
            "runs_planned": summary["runs_planned"],
            "runs_finished": summary["runs_finished"],
            "run_seconds_total": summary.get("run_seconds_total"),
            "variants": {v: {m: s[m] for m in METRICS} for v, s in summary["variants"].items()},
            "differences_vs_baseline": {
                v: {m: d[m] for m in METRICS} for v, d in summary["differences_vs_baseline"].items()
            },
            # runs that kept their best policy (--agent select_every): their last one beside it
            "selection": {
                v: {k: {m: sel[k][m] for m in METRICS} for k in ("last", "kept_minus_last")}
                for v, sel in summary.get("selection", {}).items()
            },
            # complexity and oracle against the noise control, kept (and last) policies
            "differences_vs_noise": {
                which: {v: {m: d[m] for m in METRICS} for v, d in diffs.items()}
                for which, diffs in summary.get("differences_vs_noise", {}).items()
            },
        }
    except (json.JSONDecodeError, KeyError, TypeError, AttributeError) as e:
        raise UsageError(
            f"{path}: not a compare_agents summary ({type(e).__name__}: {e})"
        ) from None


def gather(folders: list[Path]) -> dict[str, Any]:
    """Every setting's figures and the study's compute."""
    settings = [load_setting(Path(f)) for f in folders]
    for s in settings:  # the power of its seeds
        detectable = detectable_crash_rate_range(s["differences_vs_baseline"])
        s["detectable_crash_rate_80"] = None if detectable is None else list(detectable)
    seconds = [s["run_seconds_total"] for s in settings]
    return {
        "command": "python -m benchmarks.agent_study " + " ".join(map(str, folders)),
        "git_commit": git_commit(),
        "settings": settings,
        "runs_planned": sum(s["runs_planned"] for s in settings),
        "runs_finished": sum(s["runs_finished"] for s in settings),
        # one CPU per run: the study's cost in CPU-hours, and its wall time on 2 cores
        "cpu_hours": None if None in seconds else sum(seconds) / 3600,
        "wall_hours_2_cores": None if None in seconds else sum(seconds) / 3600 / 2,
    }


def _errorbar(ax: Any, x: np.ndarray, stats: list[dict[str, Any] | None], **kw: Any) -> bool:
    """Means with their intervals at x (None: no point there); False when none is drawn."""
    mean, low, high = (
        np.array([np.nan if st is None else st[k] for st in stats], float)
        for k in ("mean", "ci_low", "ci_high")
    )
    if np.isnan(mean).all():
        return False
    ax.errorbar(x, mean, yerr=[mean - low, high - mean], fmt="o", **kw)
    return True


def plot_study(study: dict[str, Any], path: Path) -> Path:
    """Per metric: each variant's value per setting (hollow: the runs' last policies, where
    they kept their best), and its difference against baseline."""
    plt = pyplot()
    settings = study["settings"]
    variants = list(dict.fromkeys(v for s in settings for v in s["variants"]))
    fig, axes = plt.subplots(2, len(METRICS), figsize=(5.2 * len(METRICS), 7), dpi=110)
    x = np.arange(len(settings))
    width = 0.8 / max(1, len(variants))
    for col, (metric, label) in enumerate(METRICS.items()):
        for row, key in enumerate(("variants", "differences_vs_baseline")):
            ax = axes[row, col]
            last_named = False  # the first hollow point names them all in the legend
            for i, v in enumerate(variants):
                offset = x + (i - (len(variants) - 1) / 2) * width
                colour = f"C{i}"  # a variant keeps its colour in every panel
                stats = [s[key].get(v, {}).get(metric) for s in settings]
                if not _errorbar(ax, offset, stats, capsize=4, label=v, color=colour):
                    continue
                if row == 0:  # the runs' last policies beside the kept ones
                    last = [s["selection"].get(v, {}).get("last", {}).get(metric) for s in settings]
                    last_named |= _errorbar(
                        ax,
                        offset + width / 3,
                        last,
                        mfc="none",
                        capsize=2,
                        alpha=0.6,
                        color=colour,
                        label=None if last_named else "hollow: last policy",
                    )
            ax.set_xticks(x, [s["setting"].replace(", ", ",\n") for s in settings])
            ax.set_xlim(-0.5, len(settings) - 0.5)
            if row == 1:
                ax.axhline(0.0, color="0.4", lw=0.8)
                ax.set_title(f"Δ {label} against baseline (paired)")
            else:
                ax.set_title(label)
            ax.legend(fontsize=8)
    finished = f"{study['runs_finished']} of {study['runs_planned']} runs"
    fig.suptitle(f"The agent study: held-out evaluation, 95 % intervals ({finished})")
    fig.tight_layout()
    return save_png(fig, path)


def _difference(d: dict[str, Any], fmt: str) -> str:
    return (
        f"{d['mean']:+{fmt}} [{d['ci_low']:{fmt}}, {d['ci_high']:{fmt}}], p {d['p_sign_flip']:.2f}"
    )


TABLE_HEADER = (
    "| setting | variant | seeds | crash rate | crash rate, last policy | mean speed [m/s] "
    "| Δ crash rate | Δ speed [m/s] |",
    "|---|---|---|---|---|---|---|---|",
)


def table_rows(study: dict[str, Any]) -> list[str]:
    """Per setting and variant: the kept policies' crash rate (and their runs' last policies'
    beside it) and speed, and the paired differences against baseline with the sign-flip p."""
    rows = []
    for s in study["settings"]:
        for v, st in s["variants"].items():
            d = s["differences_vs_baseline"].get(v)
            last = s["selection"].get(v, {}).get("last")
            cells = (
                s["setting"],
                v,
                str(st["crash_rate"]["n_seeds"]),
                format_interval(st["crash_rate"], 2),
                format_interval(last["crash_rate"], 2) if last else "",
                format_interval(st["speed"], 1),
                _difference(d["crash_rate"], ".2f") if d else "",
                _difference(d["speed"], ".1f") if d else "",
            )
            rows.append("| " + " | ".join(cells) + " |")
    return rows


CONTROL_HEADER = (
    "| setting | variant | Δ crash rate against noise | the same, last policies "
    "| Δ speed [m/s] against noise |",
    "|---|---|---|---|---|",
)


def control_rows(study: dict[str, Any]) -> list[str]:
    """Per setting that ran the ``noise`` control: each informative variant minus it, paired,
    for the kept policies and (where the runs kept their best) the same runs' last ones."""
    rows = []
    for s in study["settings"]:
        kept, last = (s["differences_vs_noise"].get(k, {}) for k in ("kept", "last"))
        for v, d in kept.items():
            cells = (
                s["setting"],
                v,
                _difference(d["crash_rate"], ".2f"),
                _difference(last[v]["crash_rate"], ".2f") if v in last else "",
                _difference(d["speed"], ".1f"),
            )
            rows.append("| " + " | ".join(cells) + " |")
    return rows


def power_sentence(study: dict[str, Any]) -> str:
    """The study's power: per setting, the range of crash-rate differences its seeds would
    most likely miss (80 % power at the 5 % level); "" where no setting has a difference."""
    parts = []
    for s in study["settings"]:
        if s["detectable_crash_rate_80"] is None:
            continue
        low, high = s["detectable_crash_rate_80"]
        found = f"{low:.2f}" if f"{low:.2f}" == f"{high:.2f}" else f"{low:.2f} to {high:.2f}"
        parts.append(f"{found} at {s['setting']}")
    if not parts:
        return ""
    return (
        "Power: with these seeds a true difference in crash rate smaller than about "
        f"{' and '.join(parts)} would most likely be missed (80 % power at the 5 % level)."
    )


def markdown(study: dict[str, Any]) -> str:
    """The table and the power sentence, as README and docs/agents.md show them."""
    lines = [*TABLE_HEADER, *table_rows(study)]
    if power := power_sentence(study):
        lines += ["", power]
    if control := control_rows(study):
        lines += ["", *CONTROL_HEADER, *control]
    if study["cpu_hours"] is not None:
        lines += [
            "",
            f"Runs finished: {study['runs_finished']} of {study['runs_planned']}, "
            f"{study['cpu_hours']:.1f} CPU-hours ({study['wall_hours_2_cores']:.1f} h on 2 cores).",
        ]
    return "\n".join(lines) + "\n"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = ArgumentParser(
        prog="python -m benchmarks.agent_study",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("folders", nargs="+", type=Path, help="compare_agents --out folders")
    p.add_argument("--png", type=Path, default=None, help="write the figure here")
    p.add_argument("--json", type=Path, default=None, help="write the figures here")
    p.add_argument("--md", type=Path, default=None, help="write the table and power sentence here")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    study = gather(args.folders)
    for s in study["settings"]:
        print(f"{s['setting']}: {s['runs_finished']} of {s['runs_planned']} runs ({s['folder']})")
        lines = [
            *((v, d["crash_rate"]) for v, d in s["differences_vs_baseline"].items()),
            *(
                (f"{v}, kept - last policy", sel["kept_minus_last"]["crash_rate"])
                for v, sel in s["selection"].items()
            ),
            *(
                (f"{v} - noise", d["crash_rate"])
                for v, d in s["differences_vs_noise"].get("kept", {}).items()
            ),
        ]
        for label, c in lines:
            print(
                f"  {label}: Δ crash rate {c['mean']:+.3f} [{c['ci_low']:.3f}, {c['ci_high']:.3f}]"
            )
    if study["cpu_hours"] is not None:
        print(
            f"compute: {study['cpu_hours']:.2f} CPU-hours ({study['wall_hours_2_cores']:.2f} h on 2 cores)"
        )
    if args.png is not None:
        print(f"figure: {plot_study(study, args.png)}")
    if args.json is not None:
        atomic_write_json(args.json, study)
    if args.md is not None:
        atomic_write_text(args.md, markdown(study))
    return study


def cli(argv: list[str] | None = None) -> int:
    """The command: :func:`main`, with bad input as one ``error:`` line and exit 2."""
    return run(main, argv)


__all__ = [
    "CONTROL_HEADER",
    "METRICS",
    "TABLE_HEADER",
    "cli",
    "control_rows",
    "gather",
    "load_setting",
    "main",
    "markdown",
    "plot_study",
    "power_sentence",
    "setting_label",
    "table_rows",
]
