"""What the campaign lead's progress page shows: volunteers, pace, agreement, what is left.

:func:`campaign_status` reads every volunteer's log (through the caches of
:mod:`envcomplex.labels.log`) and the campaign's assignment state, and returns one
JSON-ready dict: per volunteer the segments labelled and skipped, when they last answered,
labels in the last hour and per hour of labelling (the time between answers less than
:data:`IDLE_S` apart), and their agreement with the gold levels; for the campaign the
segments with a label, those still short of K labels, the segments to review, and the
agreement so far (Krippendorff's alpha and each pair's kappa, :mod:`envcomplex.labels.agree`).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from envcomplex.labels.agree import agreement
from envcomplex.labels.assign import Assigner
from envcomplex.labels.campaign import load_reviews, logs_dir
from envcomplex.labels.log import VolunteerLog, volunteers
from envcomplex.labels.merge import disputed_segments

IDLE_S = 300.0  # answers further apart than this belong to two sittings [s]


def labelling_hours(times: list[float], idle_s: float = IDLE_S) -> float:
    """Hours spent labelling: the gaps between consecutive answers shorter than ``idle_s``."""
    times = sorted(times)
    return sum(b - a for a, b in zip(times, times[1:]) if b - a < idle_s) / 3600.0


def campaign_status(
    labels_dir: str | Path,
    assigner: Assigner,
    gold: Mapping[str, tuple[int, int]],
    now: float | None = None,
    n_boot: int = 200,
) -> dict[str, Any]:
    """The figures of the module docstring."""
    now = time.time() if now is None else now
    folder = logs_dir(labels_dir)
    rows, answers = [], {}
    for name in volunteers(folder):
        state = VolunteerLog(folder, name).state()
        answers[name] = dict(state.labels)
        times = state.label_times()
        hours = labelling_hours(times)
        rows.append(
            {
                "volunteer": name,
                "labelled": len(state.labels),
                "skipped": len(state.skipped),
                "gold_labelled": sum(s in gold for s in state.labels),
                "last_answer_s_ago": None if state.last_t is None else now - state.last_t,
                "labels_last_hour": sum(t > now - 3600 for t in times),
                "labels_per_hour": len(times) / hours if hours > 0 else None,
            }
        )
    ratings = {name: {s: a[0] for s, a in given.items()} for name, given in answers.items()}
    report = (
        agreement(ratings, n_boot, 0, gold={s: g[0] for s, g in gold.items()})
        if len(ratings) >= 1
        else None
    )
    gold_rows = {g["volunteer"]: g for g in (report or {}).get("gold", [])}
    for row in rows:
        row["gold"] = gold_rows.get(row["volunteer"])
    counts = assigner.label_counts()
    short = assigner.short_of_k()
    disputed = disputed_segments(answers)
    reviews = load_reviews(labels_dir)
    return {
        "volunteers": rows,
        "segments": len(assigner.ids) + len(assigner.gold),
        "gold_segments": len(assigner.gold),
        "segments_labelled": sum(1 for s in assigner.ids if counts[s]),
        "per_segment": assigner.per_segment,
        "short_of_k": len(short),
        "short_of_k_first": [{"segment": s, "labels": n} for s, n in short[:50]],
        "to_review": len(disputed),
        "reviewed": sum(d["segment"] in reviews for d in disputed),
        "alpha_ordinal": None if report is None else report["alpha_ordinal"],
        "alpha_ci95": None if report is None else report["alpha_ci95"],
        "segments_multiply_labelled": 0 if report is None else report["segments_multiply_labelled"],
        "pairs": [] if report is None else report["pairs"],
    }


__all__ = ["IDLE_S", "campaign_status", "labelling_hours"]
