"""From answers to the Table III CSV that ``prepare`` reads: per volunteer, or merged.

``export`` writes one CSV per volunteer, every segment of the campaign a row, empty where
that volunteer gave no label. ``merge`` writes one label per segment: the median level of
the volunteers who labelled it (the lower median for an even count, so that it is always
a level someone gave and ties lean to the easier level), and ``driving`` by majority
(a tie counts as driving). Segments whose levels span 2 or more are listed for review.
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


def merge_answers(
    all_answers: Mapping[str, Answers],
) -> tuple[dict[str, tuple[int, int]], list[dict]]:
    """One ``(level, driving)`` per labelled segment, and the segments to review.

    Returns:
        ``(merged, disputed)``: ``disputed`` lists ``{"segment", "levels": {volunteer:
        level}}`` for segments whose levels differ by 2 or more.
    """
    by_segment: dict[str, dict[str, tuple[int, int]]] = {}
    for name, answers in all_answers.items():
        for sid, answer in answers.items():
            by_segment.setdefault(sid, {})[name] = answer
    merged, disputed = {}, []
    for sid, given in sorted(by_segment.items()):
        levels = [level for level, _ in given.values()]
        moving = sum(driving for _, driving in given.values())
        merged[sid] = (statistics.median_low(levels), int(2 * moving >= len(given)))
        if max(levels) - min(levels) >= 2:
            disputed.append({"segment": sid, "levels": {n: a[0] for n, a in given.items()}})
    return merged, disputed


def write_merged(
    segments: list[tuple[str, float, float]],
    all_answers: Mapping[str, Answers],
    out: str | os.PathLike[str],
    review: str | os.PathLike[str],
) -> tuple[int, list[dict]]:
    """Write the merged Table III CSV and the review list; returns (labelled, disputed)."""
    merged, disputed = merge_answers(all_answers)
    atomic_write_text(out, _table(segments, merged.get))
    names = sorted(all_answers)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["segment", "spread", *names])
    for row in disputed:
        levels = row["levels"]
        spread = max(levels.values()) - min(levels.values())
        writer.writerow([row["segment"], spread, *(levels.get(n, "") for n in names)])
    atomic_write_text(review, buffer.getvalue())
    return len(merged), disputed


__all__ = ["export_volunteer", "merge_answers", "write_merged"]
