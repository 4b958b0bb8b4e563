"""The report of ``benchmarks.compare_agents``: results.json, summary.json, report.md, PNGs.

:func:`write_report` writes them from the finished runs (figures from
:mod:`envcomplex.study.summary`); :func:`git_commit` names the code that trained them.
"""

from __future__ import annotations

import platform
import subprocess
import warnings
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from envcomplex.io import atomic_write_json, atomic_write_text
from envcomplex.plotting import pyplot, save_png
from envcomplex.study.summary import (
    CONTROL,
    METRICS,
    complex_summary,
    control_summary,
    detectable_crash_rate_range,
    level_summary,
    missing,
    selection_summary,
    summarise,
    window_summary,
)

PACKAGES = ("envcomplex", "torch", "stable-baselines3", "gymnasium", "highway-env", "numpy")


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_commit() -> str:
    """The checkout's commit, marked when tracked files differ from it."""
    try:
        root = Path(__file__).resolve().parents[2]
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        return commit + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"


def plot_learning_curves(results: dict[str, dict], variants: list[str], path: Path) -> Path:
    """Training episode return against timesteps, mean over seeds per variant."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    for v in variants:
        curves = [r["curve"] for r in results.values() if r["spec"]["variant"] == v]
        if not curves:
            continue
        horizon = max(r["spec"]["timesteps"] for r in results.values())
        edges = np.linspace(0, horizon, 21)
        binned = []
        for c in curves:
            t, y = np.asarray(c["timesteps"]), np.asarray(c["returns"])
            binned.append(
                [
                    y[(t > a) & (t <= b)].mean() if ((t > a) & (t <= b)).any() else np.nan
                    for a, b in zip(edges[:-1], edges[1:])
                ]
            )
        binned = np.asarray(binned, dtype=float)
        centre = (edges[:-1] + edges[1:]) / 2
        with warnings.catch_warnings():  # bins no episode ended in stay empty (NaN)
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(binned, axis=0)
            low, high = np.nanmin(binned, axis=0), np.nanmax(binned, axis=0)
        (line,) = ax.plot(centre, mean, label=f"{v} ({len(curves)} seeds)")
        ax.fill_between(centre, low, high, color=line.get_color(), alpha=0.15)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("training episode return")
    ax.set_title("Learning curves (mean over seeds; band: min-max)")
    ax.legend()
    fig.tight_layout()
    return save_png(fig, path)


def plot_levels(summary: dict[str, Any], path: Path) -> Path:
    """Each variant's crash rate against level: solid, held-out episodes the dial started at
    the level; dashed, the windows of plain episodes followed by a crash in the next one."""
    from envcomplex.study.stress import plot_levels as plot

    by_level, by_window = summary["by_level"], summary.get("by_window_level", {})
    windows = by_window.get("variants", {})
    names = [
        v for v in summary["variants"] if any(v in s.get("variants", {}) for s in by_level.values())
    ]
    lines = {
        v: {
            "episode": {
                k: s["variants"][v]["crash_rate"] if v in s.get("variants", {}) else None
                for k, s in by_level.items()
            },
            "window": windows.get(v, {}),
        }
        for v in names
    }
    return plot(lines, f"crash rate by level, {len(lines)} variants (95 % intervals)", path)


def plot_bars(summary: dict[str, Any], variants: list[str], path: Path) -> Path:
    """Return, crash rate and speed per variant with their 95 % intervals."""
    plt = pyplot()

    fig, axes = plt.subplots(1, len(METRICS), figsize=(4 * len(METRICS), 3.6), dpi=110)
    for ax, (metric, (label, _)) in zip(axes, METRICS.items()):
        stats = [summary["variants"][v][metric] for v in variants]
        mean, low, high = (
            np.array([np.nan if missing(s[k]) else s[k] for s in stats], float)
            for k in ("mean", "ci_low", "ci_high")
        )
        ax.bar(variants, mean, yerr=[mean - low, high - mean], capsize=4, color="#4c72b0")
        ax.set_title(label)
        ax.tick_params(axis="x", rotation=20)
    fig.suptitle("Held-out evaluation (95 % hierarchical bootstrap intervals)")
    fig.tight_layout()
    return save_png(fig, path)


def format_interval(d: dict[str, Any], digits: int = 3) -> str:
    """``mean [ci_low, ci_high]`` at ``digits`` decimals ("–" where there is no mean)."""
    if missing(d["mean"]):
        return "–"
    return f"{d['mean']:.{digits}f} [{d['ci_low']:.{digits}f}, {d['ci_high']:.{digits}f}]"


def _power_sentence(differences: dict[str, Any]) -> str:
    """What these seeds could have found: the sign-flip floor and the detectable effects."""
    detectable = detectable_crash_rate_range(differences)
    if detectable is None:
        return ""
    crash = [d["crash_rate"] for d in differences.values()]
    floor = min(d["smallest_p_sign_flip"] for d in crash)
    n = crash[0]["n_seeds"]
    low, high = (f"{w:.2f}" for w in detectable)
    return (
        f"Power: with {n} paired seed{'s' if n != 1 else ''} the sign-flip test cannot give "
        f"p below {floor:.4f}. A true difference in crash rate smaller than about "
        f"{low if low == high else f'{low} to {high}'} (80 % power at the 5 % level, from "
        "the width of each interval) would most likely be missed."
    )


def _difference_cells(d: dict[str, Any]) -> str:
    """A paired difference's table cells: interval and sign-flip p of each metric."""
    cells = []
    for m, digits in (("return", 3), ("crash_rate", 3), ("speed", 2)):
        p = d[m]["p_sign_flip"]
        cells += [format_interval(d[m], digits), "–" if missing(p) else f"{p:.3f}"]
    return " | ".join(cells)


def _kind_order(kind: str) -> int:
    from agents import CRASH_KINDS

    return CRASH_KINDS.index(kind) if kind in CRASH_KINDS else len(CRASH_KINDS)


def _settings_line(args: Any, specs: list[Any]) -> str:
    """The env options and agent hyper-parameters every run shares, in one line (``args``
    resolved: its reward and speeds are filled)."""
    agent = specs[0].agent if specs else {}
    hyper = ", ".join(f"{k} {v}" for k, v in agent.items() if k != "algo")
    return f"Env options: {args.env_options().description()}. Agent: {hyper}."


def write_report(
    out: Path,
    args: Any,
    specs: list[Any],
    results: dict[str, dict],
    failures: dict[str, str],
    command: str,
    commit: str,
) -> dict[str, Any]:
    """Write results.json, summary.json, report.md and the PNGs; return the summary."""
    variants = [
        v for v in args.variants if any(r["spec"]["variant"] == v for r in results.values())
    ]
    rows = [row for name in sorted(results) for row in results[name]["episodes"]]
    atomic_write_json(out / "results.json", rows)
    summary = _summary(rows, variants, args, specs, results, failures, command, commit)
    atomic_write_json(out / "summary.json", summary)
    lines = _header_lines(summary, args, specs, results, command)
    lines += _variant_lines(summary, variants)
    lines += _difference_lines(summary["differences_vs_baseline"])
    lines += _control_lines(summary.get("differences_vs_noise"))
    lines += _selection_lines(summary.get("selection"))
    lines += _level_lines(summary.get("by_level"))
    lines += _window_lines(summary.get("by_window_level"))
    lines += _complex_lines(summary.get("complex_levels"))
    lines += _crash_lines(summary["crash_kinds"])
    lines += _training_lines(summary["training"])
    if results:
        plot_learning_curves(results, variants, out / "learning_curves.png")
        plot_bars(summary, variants, out / "evaluation.png")
        lines += [
            "",
            "![learning curves](learning_curves.png)",
            "",
            "![evaluation](evaluation.png)",
        ]
    if summary.get("by_level"):
        plot_levels(summary, out / "levels.png")
        lines += ["", "![crash rate by level](levels.png)"]
    if failures:
        lines += ["", "## Failed runs", ""]
        for name, error in sorted(failures.items()):
            lines += [f"### {name}", "", "```", error.strip()[-2000:], "```", ""]
    atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    return summary


def _summary(rows, variants, args, specs, results, failures, command, commit) -> dict[str, Any]:
    """summary.json: the statistics of the rows, then what made them."""
    summary = summarise(rows, variants)
    selection = selection_summary(results, variants)
    control = control_summary(rows, results, variants, selection)
    levels = level_summary(results, variants)
    windows = window_summary(results, variants)
    complex_levels = complex_summary(results, variants)
    summary.update(
        {
            **({"selection": selection} if selection else {}),
            **({"by_level": levels} if levels else {}),
            **({"by_window_level": windows} if windows else {}),
            **({"complex_levels": complex_levels} if complex_levels else {}),
            **({"differences_vs_noise": control} if control else {}),
            "command": command,
            "settings": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
            "versions": _versions(),
            "git_commit": commit,
            "runs_planned": len(specs),
            "runs_finished": len(results),
            "runs_failed": sorted(failures),
            "training": {
                name: {
                    "ep_rew_mean_last100": r["ep_rew_mean_last100"],
                    "ep_len_mean_last100": r["ep_len_mean_last100"],
                    "train_s": r["train_s"],
                    "eval_s": r.get("eval_s"),
                }
                for name, r in sorted(results.items())
            },
            # one CPU per run: the study's cost in CPU-hours, whatever the workers
            "run_seconds_total": sum(
                r["train_s"] + (r.get("eval_s") or 0.0) for r in results.values()
            ),
        }
    )
    return summary


def _header_lines(summary, args, specs, results, command) -> list[str]:
    return [
        "# Agents with and without complexity",
        "",
        f"Command: `{command}`  ",
        f"Git commit: `{summary['git_commit']}`  ",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in summary["versions"].items()),
        "",
        f"Environment `{args.env}`, algorithm {args.algo}, {args.seeds} training seeds x "
        f"{args.timesteps} steps per variant, {args.eval_episodes} held-out evaluation "
        f"scenarios per run (deterministic policy). Runs finished: {len(results)} of "
        f"{len(specs)}.",
        "",
        _settings_line(args, specs),
        "",
        f"Compute: the finished runs took {summary['run_seconds_total'] / 3600:.2f} h of "
        "training and evaluation, one CPU each (divide by the workers for wall time).",
    ]


def _variant_lines(summary, variants) -> list[str]:
    lines = [
        "",
        "## Per variant (mean [95 % hierarchical bootstrap interval])",
        "",
        "| variant | return | crash rate | mean speed [m/s] | seeds |",
        "|---|---|---|---|---|",
    ]
    for v in variants:
        s = summary["variants"][v]
        lines.append(
            f"| {v} | {format_interval(s['return'])} | {format_interval(s['crash_rate'])} | {format_interval(s['speed'], 2)} "
            f"| {s['return']['n_seeds']} |"
        )
    return lines


def _difference_lines(differences: dict) -> list[str]:
    if not differences:
        return []
    return [
        "",
        "## Paired differences against baseline (variant - baseline)",
        "",
        "Paired by training seed and evaluation scenario; p from a sign-flip test on the "
        "per-seed mean differences (with few seeds, no p-value can be small: 2 seeds give "
        "p >= 0.5).",
        "",
        "| variant | Δ return | p | Δ crash rate | p | Δ speed [m/s] | p |",
        "|---|---|---|---|---|---|---|",
        *(f"| {v} | {_difference_cells(d)} |" for v, d in differences.items()),
        "",
        _power_sentence(differences),
    ]


def _control_lines(control: dict | None) -> list[str]:
    if not control:
        return []
    return [
        "",
        f"## Against the control (variant - {CONTROL})",
        "",
        f"`{CONTROL}` adds an input of the same shape that carries nothing, so a gain over "
        "baseline that it shows too is the extra input's, not the information's. Paired "
        "as above"
        + (
            ", for the policies kept and the same runs' last policies."
            if "last" in control
            else "."
        ),
        "",
        "| variant | policies | Δ return | p | Δ crash rate | p | Δ speed [m/s] | p |",
        "|---|---|---|---|---|---|---|---|",
        *(
            f"| {v} | {which} | {_difference_cells(d)} |"
            for which, diffs in control.items()
            for v, d in diffs.items()
        ),
    ]


def _level_lines(by_level: dict | None) -> list[str]:
    """Crash rate, speed and return per complexity level, and the paired difference of each
    variant's crash rate against baseline."""
    if not by_level:
        return []
    lines = [
        "",
        "## By complexity level (held-out episodes started at each level by the dial)",
        "",
        "Each run's policy on the same scenarios per level (`levels=[k]`, "
        "docs/env.md#the-complexity-dial-traffic-of-a-chosen-level); mean [95 % "
        "hierarchical bootstrap interval]; Δ paired against baseline by seed and scenario.",
        "",
        "| level | variant | crash rate | mean speed [m/s] | return | Δ crash rate | p |",
        "|---|---|---|---|---|---|---|",
    ]
    for level, s in by_level.items():
        if "unreachable" in s:
            lines.append(f"| {level} | – | not reachable | | | | |")
            continue
        for v, m in s["variants"].items():
            d = s["differences_vs_baseline"].get(v)
            delta, p = ("", "") if d is None else (
                format_interval(d["crash_rate"]),
                "–" if missing(d["crash_rate"]["p_sign_flip"])
                else f"{d['crash_rate']['p_sign_flip']:.3f}",
            )  # fmt: skip
            lines.append(
                f"| {level} | {v} | {format_interval(m['crash_rate'])} | "
                f"{format_interval(m['speed'], 2)} | {format_interval(m['return'])} | "
                f"{delta} | {p} |"
            )
    return lines


def _window_lines(by_window: dict | None) -> list[str]:
    """Per level, the share of plain held-out windows followed by a crash, and each
    variant's paired difference against baseline."""
    if not by_window:
        return []
    w = by_window["window_s"]
    lines = [
        "",
        f"## By the level of each {w:g} s window (plain held-out episodes)",
        "",
        f"Every window of the last {w:g} s ending at a policy step, until the ego crashes, "
        f"by its rubric level: the share followed by a crash within the next {w:g} s; mean "
        "[95 % bootstrap interval over episodes, pooled over seeds]; Δ paired against "
        "baseline by seed and scenario.",
        "",
        "| level | variant | windows | crashes | crash rate | Δ crash rate |",
        "|---|---|---|---|---|---|",
    ]
    levels = next(iter(by_window["variants"].values()))
    for level in levels:
        for v, table in by_window["variants"].items():
            c, d = table[level], by_window["differences_vs_baseline"].get(v)
            delta = "" if d is None else format_interval(d[level])
            lines.append(
                f"| {level} | {v} | {c['windows']} | {c['crashes']} | "
                f"{format_interval(c)} | {delta} |"
            )
    return lines


def _complex_lines(complex_levels: dict | None) -> list[str]:
    """Levels 3 and 4 together, both ways, with each variant's paired difference to
    baseline and what the seeds could find."""
    if not complex_levels:
        return []
    name = complex_levels["levels"]
    episode, window = complex_levels.get("episode"), complex_levels.get("window")
    variants = list((episode or window)["variants"])
    lines = [
        "",
        f"## Complex traffic: levels {name} together",
        "",
        f"Started at level {name}: the dial's held-out episodes of both levels (paired by "
        f"seed, level and scenario). Windows at {name}: the plain episodes' windows of either "
        "level followed by a crash within the next window.",
        "",
        f"| variant | crash rate, started at {name} | Δ crash rate | p | Δ detectable (80 % power) "
        f"| windows at {name} | crash rate after them | Δ crash rate |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for v in variants:
        cells = [v]
        if episode and v in episode["variants"]:
            d = episode["differences_vs_baseline"].get(v, {}).get("crash_rate")
            cells.append(format_interval(episode["variants"][v]["crash_rate"]))
            cells += (
                ["", "", ""]
                if d is None
                else [
                    format_interval(d),
                    "–" if missing(d["p_sign_flip"]) else f"{d['p_sign_flip']:.3f}",
                    "–" if missing(d["detectable_80"]) else f"{d['detectable_80']:.3f}",
                ]
            )
        else:
            cells += ["–", "", "", ""]
        if window and v in window["variants"]:
            c, d = window["variants"][v][name], window["differences_vs_baseline"].get(v)
            cells += [
                str(c["windows"]),
                format_interval(c),
                "" if d is None else format_interval(d[name]),
            ]
        else:
            cells += ["–", "–", ""]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _selection_lines(selection: dict | None) -> list[str]:
    if not selection:
        return []
    lines = [
        "",
        "## What selection kept (each run's best policy on validation scenarios)",
        "",
        "Every few thousand steps the run played its policy on validation scenarios, "
        "neither training nor held-out ones, and kept the one with the best mean return "
        "(`agents.SelectBest`). The rows above are of the policies kept; here is each "
        "run's last policy beside them, and the difference, paired by seed and scenario.",
        "",
        "| variant | crash rate, last | Δ crash rate (kept - last) | mean speed, last "
        "| Δ speed (kept - last) | kept at step |",
        "|---|---|---|---|---|---|",
    ]
    for v, sel in selection.items():
        last, diff = sel["last"], sel["kept_minus_last"]
        steps = ", ".join(str(t) for t in sel["kept_at_timesteps"])
        lines.append(
            f"| {v} | {format_interval(last['crash_rate'])} | {format_interval(diff['crash_rate'])} "
            f"| {format_interval(last['speed'], 2)} | {format_interval(diff['speed'], 2)} | {steps} |"
        )
    return lines


def _crash_lines(crash_kinds: dict) -> list[str]:
    if not any(sum(c.values()) for c in crash_kinds.values()):
        return []
    kinds = sorted({k for c in crash_kinds.values() for k in c}, key=_kind_order)
    lines = [
        "",
        "## How the agents crashed (crashed episodes of each kind)",
        "",
        "`rear-end`: the ego ran into the vehicle ahead in its lane; `struck from behind`; "
        "`side`: the two were in different lanes (a lane change); `other`: an object or "
        "the road's edge.",
        "",
        "| variant | " + " | ".join(kinds) + " |",
        "|---|" + "---|" * len(kinds),
    ]
    for v, c in crash_kinds.items():
        lines.append(f"| {v} | " + " | ".join(str(c.get(k, 0)) for k in kinds) + " |")
    return lines


def _training_lines(training: dict) -> list[str]:
    lines = [
        "",
        "## Training",
        "",
        "| run | ep_rew_mean (last 100) | ep_len_mean | train s | eval s |",
        "|---|---|---|---|---|",
    ]
    for name, t in training.items():
        rew = "–" if t["ep_rew_mean_last100"] is None else f"{t['ep_rew_mean_last100']:.2f}"
        length = "–" if t["ep_len_mean_last100"] is None else f"{t['ep_len_mean_last100']:.1f}"
        evals = "–" if t["eval_s"] is None else f"{t['eval_s']:.0f}"
        lines.append(f"| {name} | {rew} | {length} | {t['train_s']:.0f} | {evals} |")
    return lines


__all__ = [
    "format_interval",
    "git_commit",
    "plot_bars",
    "plot_levels",
    "plot_learning_curves",
    "write_report",
]
