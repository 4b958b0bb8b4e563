"""From answers to the Table III CSV that ``prepare`` reads: per volunteer, or merged.

``export`` writes one CSV per volunteer, every segment of the campaign a row, empty where
that volunteer gave no label. ``merge`` writes one label per segment: the level the lead set
in the review view where there is one, else the lead's gold level for a gold segment, else
the median level of the volunteers who labelled it (the lower median for an even count, so
that it is always a level someone gave and ties lean to the easier level), and ``driving``
likewise (by majority among volunteers, a tie counting as driving). Segments whose
volunteers' levels span 2 or more are listed for review, with the level the lead set.
Practice answers are never merged.
"""

from __future__ import annotations

import csv
import io
import os
import statistics
from collections.abc import Mapping
from pathlib import Path

from envcomplex.data.labels import COLUMNS
from envcomplex.io import atomic_write_text
from envcomplex.labels.segments import segment_id

Answers = Mapping[str, tuple[int, int]]  # segment id -> (level, driving)


def _table(segments, answer_of) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(COLUMNS)
    for video, start_s, end_s in segments:
        answer = answer_of(segment_id(video, start_s))
        level, driving = ("", "") if answer is None else answer
        writer.writerow([video, f"{start_s:g}", f"{end_s:g}", level, driving])
    return buffer.getvalue()


def export_volunteer(
    segments: list[tuple[str, float, float]], answers: Answers, out: str | os.PathLike[str]
) -> Path:
    """Write one volunteer's Table III CSV (every segment; empty where unlabelled)."""
    return atomic_write_text(out, _table(segments, answers.get))


def disputed_segments(all_answers: Mapping[str, Answers]) -> list[dict]:
    """``{"segment", "levels": {volunteer: level}}`` of every segment whose volunteers'
    levels differ by 2 or more, by segment id."""
    by_segment: dict[str, dict[str, int]] = {}
    for name, answers in all_answers.items():
        for sid, (level, _) in answers.items():
            by_segment.setdefault(sid, {})[name] = level
    return [
        {"segment": sid, "levels": levels}
        for sid, levels in sorted(by_segment.items())
        if max(levels.values()) - min(levels.values()) >= 2
    ]


def merge_answers(
    all_answers: Mapping[str, Answers],
    reviews: Answers | None = None,
    gold: Answers | None = None,
) -> tuple[dict[str, tuple[int, int]], list[dict]]:
    """One ``(level, driving)`` per labelled segment, and the segments to review.

    Args:
        all_answers: volunteer -> segment id -> ``(level, driving)``.
        reviews: the lead's final levels from the review view (they win).
        gold: the lead's gold levels (they win over volunteers').

    Returns:
        ``(merged, disputed)`` (:func:`disputed_segments`).
    """
    by_segment: dict[str, list[tuple[int, int]]] = {}
    for answers in all_answers.values():
        for sid, answer in answers.items():
            by_segment.setdefault(sid, []).append(answer)
    merged = {}
    for sid, given in sorted(by_segment.items()):
        moving = sum(driving for _, driving in given)
        merged[sid] = (statistics.median_low(lv for lv, _ in given), int(2 * moving >= len(given)))
    merged.update(gold or {})
    merged.update(reviews or {})
    return dict(sorted(merged.items())), disputed_segments(all_answers)


def write_merged(
    segments: list[tuple[str, float, float]],
    all_answers: Mapping[str, Answers],
    out: str | os.PathLike[str],
    review: str | os.PathLike[str],
    reviews: Answers | None = None,
    gold: Answers | None = None,
) -> tuple[int, list[dict]]:
    """Write the merged Table III CSV and the review list (each disputed segment's spread,
    the lead's ``reviewed`` level where set, every volunteer's level); returns (labelled,
    disputed)."""
    merged, disputed = merge_answers(all_answers, reviews, gold)
    atomic_write_text(out, _table(segments, merged.get))
    names = sorted(all_answers)
    reviews = reviews or {}
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["segment", "spread", "reviewed", *names])
    for row in disputed:
        levels = row["levels"]
        spread = max(levels.values()) - min(levels.values())
        final = reviews[row["segment"]][0] if row["segment"] in reviews else ""
        writer.writerow([row["segment"], spread, final, *(levels.get(n, "") for n in names)])
    atomic_write_text(review, buffer.getvalue())
    return len(merged), disputed


__all__ = ["disputed_segments", "export_volunteer", "merge_answers", "write_merged"]
