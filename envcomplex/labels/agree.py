"""Agreement between volunteers: weighted kappa per pair, Krippendorff's alpha overall.

- Per pair: Cohen's kappa with quadratic weights (levels are ordinal), on the segments
  both labelled (scikit-learn's ``cohen_kappa_score``).
- Overall: Krippendorff's alpha with the ordinal metric, over every segment labelled by
  at least two volunteers, and a percentile bootstrap interval resampling those segments.
- Per volunteer: the share of each level, beside the paper's Table II.
- Per volunteer, where the campaign has gold segments (a lead's known levels): quadratic
  kappa and the exact share against gold, on the gold segments they labelled; a volunteer
  below ``min_kappa`` (or, where kappa is undefined because one level fills both sides,
  below half exact) is flagged.
- A confusion matrix between volunteers (every ordered pair of labels of one segment).

Alpha (Krippendorff, *Content Analysis*, ch. 12): from the coincidence matrix ``o`` (each
unit with ``m`` values adds ``1 / (m - 1)`` for each ordered pair of its values) and the
value totals ``n_c``, ``alpha = 1 - D_o / D_e``, ``D_o = sum o_ck d_ck / n``,
``D_e = sum n_c n_k d_ck / (n (n - 1))``, with the ordinal distance
``d_ck = (sum_{g=c..k} n_g - (n_c + n_k) / 2) ** 2``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from envcomplex.labels.levels import N_LEVELS, TABLE_II_PERCENT
from envcomplex.plotting import pyplot, save_png

Ratings = Mapping[str, Mapping[str, int]]  # volunteer -> segment id -> level


def units(ratings: Ratings) -> dict[str, list[int]]:
    """Segment id -> the levels it got, for segments labelled by two volunteers or more."""
    by_segment: dict[str, list[int]] = {}
    for levels in ratings.values():
        for sid, level in levels.items():
            by_segment.setdefault(sid, []).append(int(level))
    return {sid: v for sid, v in sorted(by_segment.items()) if len(v) >= 2}


def coincidences(values: Sequence[Sequence[int]], n_levels: int = N_LEVELS) -> np.ndarray:
    """The ``(n_levels, n_levels)`` coincidence matrix of units of two or more values."""
    o = np.zeros((n_levels, n_levels))
    for unit in values:
        m = len(unit)
        if m < 2:
            continue
        counts = np.bincount(unit, minlength=n_levels).astype(float)
        o += (np.outer(counts, counts) - np.diag(counts)) / (m - 1)
    return o


def alpha_ordinal(values: Sequence[Sequence[int]], n_levels: int = N_LEVELS) -> float:
    """Krippendorff's alpha, ordinal metric; NaN where there is no disagreement to expect."""
    o = coincidences(values, n_levels)
    n_c = o.sum(axis=1)
    n = n_c.sum()
    if n < 2:
        return float("nan")
    cum = np.concatenate([[0.0], np.cumsum(n_c)])
    c, k = np.meshgrid(np.arange(n_levels), np.arange(n_levels), indexing="ij")
    lo, hi = np.minimum(c, k), np.maximum(c, k)
    delta = (cum[hi + 1] - cum[lo] - (n_c[c] + n_c[k]) / 2) ** 2
    observed = (o * delta).sum() / n
    expected = (np.outer(n_c, n_c) * delta).sum() / (n * (n - 1))
    return float("nan") if expected == 0 else float(1.0 - observed / expected)


def bootstrap_alpha(
    values: Sequence[Sequence[int]], n_boot: int = 1000, seed: int = 0, level: float = 0.95
) -> tuple[float, float]:
    """A percentile bootstrap interval of :func:`alpha_ordinal`, resampling units."""
    if len(values) < 2:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    draws = [
        alpha_ordinal([values[i] for i in rng.integers(0, len(values), len(values))])
        for _ in range(n_boot)
    ]
    draws = np.array([d for d in draws if not math.isnan(d)])
    if not len(draws):
        return float("nan"), float("nan")
    tail = 100 * (1 - level) / 2
    return float(np.percentile(draws, tail)), float(np.percentile(draws, 100 - tail))


def pair_kappas(ratings: Ratings) -> list[dict]:
    """Quadratic-weighted Cohen's kappa of every pair of volunteers, on shared segments."""
    rows = []
    for a, b in itertools.combinations(sorted(ratings), 2):
        common = sorted(set(ratings[a]) & set(ratings[b]))
        x = [ratings[a][s] for s in common]
        y = [ratings[b][s] for s in common]
        kappa = _kappa(x, y)
        exact = float(np.mean(np.equal(x, y))) if common else float("nan")
        rows.append({"a": a, "b": b, "segments": len(common), "kappa": kappa, "exact": exact})
    return rows


def pair_confusion(ratings: Ratings) -> np.ndarray:
    """``(5, 5)`` counts of (one volunteer's level, another's) over every ordered pair of
    labels of a segment; symmetric."""
    matrix = np.zeros((N_LEVELS, N_LEVELS), np.int64)
    for unit in units(ratings).values():
        for i, j in itertools.permutations(range(len(unit)), 2):
            matrix[unit[i], unit[j]] += 1
    return matrix


def _kappa(x: Sequence[int], y: Sequence[int]) -> float:
    from sklearn.metrics import cohen_kappa_score

    if len(x) < 2 or len(set(x) | set(y)) < 2:
        return float("nan")
    return float(cohen_kappa_score(x, y, labels=list(range(N_LEVELS)), weights="quadratic"))


def gold_agreement(ratings: Ratings, gold: Mapping[str, int], min_kappa: float = 0.6) -> list[dict]:
    """Each volunteer against the gold levels: segments, quadratic kappa, exact share, and
    whether they are flagged (module docstring)."""
    rows = []
    for name in sorted(ratings):
        common = sorted(set(ratings[name]) & set(gold))
        x = [ratings[name][s] for s in common]
        y = [gold[s] for s in common]
        kappa = _kappa(x, y)
        exact = float(np.mean(np.equal(x, y))) if common else float("nan")
        flagged = bool(common) and (kappa < min_kappa if not math.isnan(kappa) else exact < 0.5)
        rows.append({"volunteer": name, "segments": len(common), "kappa": kappa,
                     "exact": exact, "flagged": flagged})  # fmt: skip
    return rows


def distributions(ratings: Ratings) -> dict[str, dict]:
    """Per volunteer: segments labelled and the share of each level [%], with Table II."""
    out = {}
    for name in sorted(ratings):
        counts = np.bincount(list(ratings[name].values()), minlength=N_LEVELS)[:N_LEVELS]
        total = int(counts.sum())
        out[name] = {
            "segments": total,
            "percent": [100 * c / total if total else float("nan") for c in counts],
        }
    out["Table II"] = {"segments": 7860, "percent": list(TABLE_II_PERCENT)}
    return out


def agreement(
    ratings: Ratings,
    n_boot: int = 1000,
    seed: int = 0,
    gold: Mapping[str, int] | None = None,
    min_kappa: float = 0.6,
) -> dict:
    """Every figure of the module docstring, as one JSON-ready dict (``gold`` and
    ``gold_min_kappa`` only where there are gold levels)."""
    values = list(units(ratings).values())
    low, high = bootstrap_alpha(values, n_boot, seed)
    report = {
        "volunteers": sorted(ratings),
        "segments_multiply_labelled": len(values),
        "alpha_ordinal": alpha_ordinal(values),
        "alpha_ci95": [low, high],
        "bootstrap": {"draws": n_boot, "seed": seed},
        "pairs": pair_kappas(ratings),
        "distribution": distributions(ratings),
        "confusion": pair_confusion(ratings).tolist(),
    }
    if gold:
        report["gold"] = gold_agreement(ratings, gold, min_kappa)
        report["gold_min_kappa"] = min_kappa
    return report


def _figure(value: float, digits: int = 3) -> str:
    return "n/a" if value is None or math.isnan(value) else f"{value:.{digits}f}"


def agreement_markdown(report: dict) -> str:
    """The report of :func:`agreement` as Markdown tables."""
    low, high = report["alpha_ci95"]
    lines = [
        f"Krippendorff's alpha (ordinal): {_figure(report['alpha_ordinal'])} "
        f"(95 % bootstrap interval {_figure(low)} .. {_figure(high)}, "
        f"{report['segments_multiply_labelled']} segments labelled by two or more)",
        "",
        "| volunteer A | volunteer B | shared segments | quadratic kappa | exact agreement |",
        "|---|---|---|---|---|",
    ]
    for p in report["pairs"]:
        lines.append(
            f"| {p['a']} | {p['b']} | {p['segments']} | {_figure(p['kappa'])} | "
            f"{_figure(100 * p['exact'], 1)} % |"
        )
    lines += ["", "| volunteer | segments | " + " | ".join(f"{k} (%)" for k in range(N_LEVELS))]
    lines.append("|---" * (N_LEVELS + 2) + "|")
    for name, d in report["distribution"].items():
        shares = " | ".join(_figure(p, 1) for p in d["percent"])
        lines.append(f"| {name} | {d['segments']} | {shares} |")
    if report.get("gold"):
        lines += [
            "",
            f"Against the gold levels (flagged: quadratic kappa below "
            f"{report['gold_min_kappa']:g}):",
            "",
            "| volunteer | gold segments | quadratic kappa | exact agreement | flagged |",
            "|---|---|---|---|---|",
        ]
        for g in report["gold"]:
            lines.append(
                f"| {g['volunteer']} | {g['segments']} | {_figure(g['kappa'])} | "
                f"{_figure(100 * g['exact'], 1)} % | {'**yes**' if g['flagged'] else 'no'} |"
            )
    return "\n".join(lines) + "\n"


def plot_pair_confusion(matrix: np.ndarray, path: str | Path) -> Path:
    """Draw the between-volunteer confusion matrix (row-normalised shares) as a PNG."""
    plt = pyplot()

    matrix = np.asarray(matrix)
    rows = matrix.sum(axis=1, keepdims=True)
    share = np.divide(matrix, rows, out=np.zeros(matrix.shape), where=rows > 0)
    fig, ax = plt.subplots(figsize=(4.6, 4.0), dpi=120)
    ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
    for i, j in itertools.product(range(len(matrix)), repeat=2):
        ax.text(j, i, str(matrix[i, j]), ha="center", va="center",
                color="white" if share[i, j] > 0.5 else "black", fontsize=9)  # fmt: skip
    ax.set_xlabel("another volunteer's level")
    ax.set_ylabel("one volunteer's level")
    ax.set_xticks(range(len(matrix)))
    ax.set_yticks(range(len(matrix)))
    ax.set_title("Levels given to the same segment")
    fig.tight_layout()
    return save_png(fig, path)


__all__ = [
    "agreement",
    "agreement_markdown",
    "alpha_ordinal",
    "bootstrap_alpha",
    "coincidences",
    "distributions",
    "gold_agreement",
    "pair_confusion",
    "pair_kappas",
    "plot_pair_confusion",
    "units",
]
