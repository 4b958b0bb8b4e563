"""The statistics of a comparison: per-variant intervals and paired differences.

Rows are held-out episodes (``variant``, ``seed``, ``scenario_seed`` and the metrics). Each
variant gets hierarchical-bootstrap intervals over seeds, then scenarios
(:func:`summarise`); differences are paired by training seed and scenario, with a
sign-flip p and the smallest difference the seeds would find
(:func:`paired_difference`), against ``baseline``, against the :data:`CONTROL`
(:func:`control_summary`), and between the policies a run kept and its last
(:func:`selection_summary`); level by level, over episodes the dial started at each level
(:func:`level_summary`) and over the windows of plain episodes (:func:`window_summary`).
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from envcomplex.stats import (
    bootstrap_ci,
    detectable_difference,
    sign_flip_p_value,
    smallest_sign_flip_p,
)

METRICS = {  # key in an episode row -> (label, how a row gives the value)
    "return": ("return", lambda r: r["episode_return"]),
    "crash_rate": ("crash rate", lambda r: float(r["crashed"])),
    "speed": ("mean speed [m/s]", lambda r: r["mean_speed"]),
}
# the control variant: an input of the complexity's shape that carries nothing
CONTROL = "noise"


def _by_seed(rows: list[dict], variant: str, metric: str) -> dict[int, dict[int, float]]:
    """{seed: {scenario_seed: value}} of one variant."""
    pick = METRICS[metric][1]
    out: dict[int, dict[int, float]] = defaultdict(dict)
    for r in rows:
        if r["variant"] == variant:
            out[r["seed"]][r["scenario_seed"]] = float(pick(r))
    return out


def crash_kinds(rows: list[dict], variants: list[str]) -> dict[str, dict[str, int]]:
    """Per variant, how many crashed episodes were of each kind (``agents.CRASH_KINDS``);
    rows of runs older than the field count as ``unknown``."""
    from agents import CRASH_KINDS

    out = {}
    for v in variants:
        crashed = [r for r in rows if r["variant"] == v and r["crashed"]]
        counts = {k: sum(r.get("crash_kind") == k for r in crashed) for k in CRASH_KINDS}
        unknown = sum(not r.get("crash_kind") for r in crashed)
        out[v] = {**counts, **({"unknown": unknown} if unknown else {})}
    return out


def _intervals(rows: list[dict], variant: str) -> dict[str, Any]:
    """One variant's hierarchical-bootstrap interval of each metric (seeds, then scenarios)."""
    return {
        m: bootstrap_ci([list(s.values()) for s in _by_seed(rows, variant, m).values()]).to_dict()
        for m in METRICS
    }


def summarise(rows: list[dict], variants: list[str]) -> dict[str, Any]:
    """Per-variant intervals and paired differences against ``baseline``."""
    summary: dict[str, Any] = {"variants": {}, "differences_vs_baseline": {}}
    for v in variants:
        summary["variants"][v] = _intervals(rows, v)
    summary["crash_kinds"] = crash_kinds(rows, variants)
    if "baseline" in variants:
        summary["differences_vs_baseline"] = differences(
            rows, "baseline", [v for v in variants if v != "baseline"]
        )
    return summary


def differences(rows: list[dict], reference: str, others: list[str]) -> dict[str, Any]:
    """Each of ``others`` minus ``reference``, paired by seed and scenario, per metric."""
    return {
        v: {
            m: paired_difference(_by_seed(rows, reference, m), _by_seed(rows, v, m))
            for m in METRICS
        }
        for v in others
    }


def control_summary(
    rows: list[dict], results: dict[str, dict], variants: list[str], selection: dict[str, Any]
) -> dict[str, Any]:
    """The informative variants (``complexity``, ``oracle``) against :data:`CONTROL`, the
    input of the same shape that carries nothing, paired: for the policies the report
    ``rows`` are of (``kept``) and, where every run kept its best, their last policies
    (``last``, from ``results``). Empty when the control or no informative variant ran."""
    informative = [v for v in variants if v not in ("baseline", CONTROL)]
    if CONTROL not in variants or not informative:
        return {}
    out = {"kept": differences(rows, CONTROL, informative)}
    if all(v in selection for v in (CONTROL, *informative)):
        last = [row for _, r in sorted(results.items()) for row in _last_rows(r)]
        out["last"] = differences(last, CONTROL, informative)
    return out


def level_summary(results: dict[str, dict], variants: list[str]) -> dict[str, Any]:
    """Per complexity level, the held-out episodes started there by the dial
    (``episodes_by_level`` of each run): per-variant intervals and paired differences
    against ``baseline``, as :func:`summarise` gives them; a level no run could reach gives
    the reason. Empty where no run has them."""
    by_level: dict[str, list[dict]] = defaultdict(list)
    unreachable: dict[str, str] = {}
    for _, r in sorted(results.items()):
        for level, cell in r.get("episodes_by_level", {}).items():
            if "unreachable" in cell:
                unreachable[level] = cell["unreachable"]
            else:
                by_level[level] += cell["episodes"]
    out: dict[str, Any] = {}
    for level in sorted(set(by_level) | set(unreachable)):
        rows = by_level.get(level)
        if rows:
            present = [v for v in variants if any(r["variant"] == v for r in rows)]
            out[level] = summarise(rows, present)
        else:
            out[level] = {"unreachable": unreachable[level]}
    return out


def window_summary(
    results: dict[str, dict],
    variants: list[str],
    n_boot: int = 2000,
    groups: dict[str, tuple[int, ...]] | None = None,
) -> dict:
    """Per complexity level (or group of levels, ``{name: levels}``), the share of plain
    held-out windows followed by a crash within the next window (the runs'
    ``window_episodes``, pooled over training seeds, with an episode bootstrap:
    :func:`envcomplex.study.stress.window_table`), and each variant's difference to
    ``baseline`` paired by training seed and scenario. Empty where no run has them."""
    from envcomplex.study.roc import first_full_step
    from envcomplex.study.stress import paired_window_difference, window_table

    episodes: dict[str, list[dict]] = defaultdict(list)
    steps = window_s = 0.0
    for _, r in sorted(results.items()):
        w, spec = r.get("window_episodes"), r["spec"]
        if w:
            window_s = w["window_s"]
            steps = first_full_step(window_s, w["policy_hz"])
            episodes[spec["variant"]] += [
                {**e, "seed": f"{spec['seed']}/{e['seed']}"} for e in w["episodes"]
            ]
    if not episodes:
        return {}
    present = [v for v in variants if v in episodes]
    return {
        "window_s": window_s,
        "variants": {
            v: window_table(episodes[v], steps, steps, n_boot, groups=groups) for v in present
        },
        "differences_vs_baseline": {
            v: paired_window_difference(
                episodes["baseline"], episodes[v], steps, steps, n_boot, groups=groups
            )
            for v in present
            if v != "baseline" and "baseline" in episodes
        },
    }


COMPLEX_LEVELS = {"3-4": (3, 4)}  # the complex traffic the level study asks about


def complex_summary(results: dict[str, dict], variants: list[str], n_boot: int = 2000) -> dict:
    """Levels 3 and 4 together (:data:`COMPLEX_LEVELS`), both ways: the held-out episodes the
    dial started at either level, paired by seed, level and scenario (:func:`summarise`), and
    the windows of either level in plain episodes (:func:`window_summary`). Empty where no
    run has either."""
    ((name, levels),) = COMPLEX_LEVELS.items()
    rows = [
        {**e, "scenario_seed": f"{level}/{e['scenario_seed']}"}
        for _, r in sorted(results.items())
        for level in levels
        for e in r.get("episodes_by_level", {}).get(str(level), {}).get("episodes", [])
    ]
    out: dict[str, Any] = {"levels": name}
    if rows:
        present = [v for v in variants if any(r["variant"] == v for r in rows)]
        out["episode"] = summarise(rows, present)
    if windows := window_summary(results, variants, n_boot, groups=COMPLEX_LEVELS):
        out["window"] = windows
    return out if len(out) > 1 else {}


def _last_rows(result: dict[str, Any]) -> list[dict]:
    """A run's last policy's held-out episodes, as report rows (variant and seed added)."""
    spec = result["spec"]
    return [
        {**e, "variant": spec["variant"], "seed": spec["seed"]}
        for e in result.get("episodes_last", [])
    ]


def paired_difference(
    base: dict[int, dict[int, float]], other: dict[int, dict[int, float]]
) -> dict[str, Any]:
    """``other - base`` paired by training seed and scenario (both ``{seed: {scenario:
    value}}``): its interval, the sign-flip p of the per-seed means, and its power."""
    per_seed = []
    for seed in sorted(set(base) & set(other)):
        shared = sorted(set(base[seed]) & set(other[seed]))
        per_seed.append([other[seed][k] - base[seed][k] for k in shared])
    interval = bootstrap_ci(per_seed)
    seed_means = [float(np.mean(d)) for d in per_seed if d]
    return {
        **interval.to_dict(),
        "p_sign_flip": sign_flip_p_value(seed_means),
        "smallest_p_sign_flip": smallest_sign_flip_p(max(1, len(seed_means))),
        "detectable_80": detectable_difference(interval),
    }


def selection_summary(results: dict[str, dict], variants: list[str]) -> dict[str, Any]:
    """Per variant whose runs kept their best validated policy (``agents.SelectBest``): the
    last policies' figures and the difference the choice made (kept - last), paired."""
    out: dict[str, Any] = {}
    for v in variants:
        runs = [r for _, r in sorted(results.items()) if r["spec"]["variant"] == v]
        if not runs or not all("episodes_last" in r for r in runs):
            continue
        kept = [row for r in runs for row in r["episodes"]]
        last = [row for r in runs for row in _last_rows(r)]
        out[v] = {
            "last": _intervals(last, v),
            "kept_minus_last": {
                m: paired_difference(_by_seed(last, v, m), _by_seed(kept, v, m)) for m in METRICS
            },
            "kept_at_timesteps": [r["selection"]["chosen_timesteps"] for r in runs],
        }
    return out


def missing(value: float | None) -> bool:
    return value is None or value != value  # None after JSON, NaN before


def detectable_crash_rate_range(differences: dict[str, Any]) -> tuple[float, float] | None:
    """The smallest and largest crash-rate difference against baseline that these seeds
    find with 80 % power at the 5 % level, over the variants (None: none is known)."""
    found = [d["crash_rate"].get("detectable_80") for d in differences.values()]
    found = [f for f in found if not missing(f)]
    return (min(found), max(found)) if found else None


__all__ = [
    "COMPLEX_LEVELS",
    "CONTROL",
    "METRICS",
    "complex_summary",
    "control_summary",
    "crash_kinds",
    "detectable_crash_rate_range",
    "differences",
    "level_summary",
    "missing",
    "paired_difference",
    "selection_summary",
    "summarise",
    "window_summary",
]
