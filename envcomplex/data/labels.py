"""Complexity labels: a CSV of one row per 4-second segment, checked row by row.

The format (the paper's Table III, one video after another)::

    video,start_s,end_s,complexity,driving
    01b0505f-5f564e84,0,4,1,1
    01b0505f-5f564e84,4,8,2,1

``complexity`` is 0 (easy) .. 4 (most complex), ``driving`` 1 when the car moves and 0
when it stands. An empty ``complexity`` marks a segment nobody labelled yet (it is listed
as skipped, not trained on). :func:`read_labels` rejects, with the file and line number,
bad numbers, out-of-range values, duplicate and overlapping segments of one video, and
videos the dataset does not have. :func:`write_template` writes every segment of every
video with empty labels for people to fill in (``python -m envcomplex.labels template``).
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import os
from collections import Counter
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path

from envcomplex.cli import UsageError, positive
from envcomplex.data.keyframes import VideoError, probe_video
from envcomplex.data.sources import find_sources
from envcomplex.io import atomic_write_text

COLUMNS = ("video", "start_s", "end_s", "complexity", "driving")
SEGMENT_S = 4.0  # the paper's sample length [s]
N_LEVELS = 5  # complexity levels 0 (easy) .. 4 (most complex), Table III


class LabelError(ValueError):
    """A labels file is malformed; the message names the file and the line."""


@dataclass(frozen=True)
class SegmentLabel:
    """One row of a labels file (``complexity``/``driving`` are None where left empty)."""

    video: str
    start_s: float
    end_s: float
    complexity: int | None
    driving: int | None
    line: int


def _integer(text: str, allowed: range, where: str, column: str) -> int | None:
    text = text.strip()
    if not text:
        return None
    try:
        value = int(text)
    except ValueError:
        raise LabelError(f"{where}: {column} {text!r} is not an integer") from None
    if value not in allowed:
        raise LabelError(f"{where}: {column} {value} outside {allowed.start}..{allowed.stop - 1}")
    return value


def _seconds(text: str, where: str, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise LabelError(f"{where}: {column} {text!r} is not a number") from None
    if not math.isfinite(value) or value < 0:
        raise LabelError(f"{where}: {column} {text!r} must be a finite number >= 0")
    return value


def read_labels(
    path: str | os.PathLike[str],
    videos: Collection[str] | None = None,
    n_classes: int = N_LEVELS,
) -> list[SegmentLabel]:
    """Read and check a labels file; ``videos`` (if given) are the names that exist.

    Raises:
        LabelError: naming the file and line of the first bad row.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise LabelError(f"{path}: cannot read: {e}") from None
    reader = csv.DictReader(io.StringIO(text))
    header = [h.strip() for h in (reader.fieldnames or [])]
    if set(header) != set(COLUMNS) or len(header) != len(COLUMNS):
        unknown = [h for h in header if h not in COLUMNS]
        absent = [c for c in COLUMNS if c not in header]
        raise LabelError(
            f"{path}:1: header must be {','.join(COLUMNS)}"
            + (f"; unknown column(s) {unknown}" if unknown else "")
            + (f"; missing column(s) {absent}" if absent else "")
        )
    reader.fieldnames = header
    rows: list[SegmentLabel] = []
    seen: dict[tuple[str, float, float], int] = {}
    for row in reader:
        where = f"{path}:{reader.line_num}"
        if None in row or any(v is None for v in row.values()):
            raise LabelError(f"{where}: expected {len(COLUMNS)} fields")
        if not any(v.strip() for v in row.values()):
            continue
        video = row["video"].strip()
        if not video:
            raise LabelError(f"{where}: video is empty")
        if videos is not None and video not in videos:
            raise LabelError(f"{where}: unknown video {video!r} (not in the dataset)")
        start_s = _seconds(row["start_s"], where, "start_s")
        end_s = _seconds(row["end_s"], where, "end_s")
        if end_s <= start_s:
            raise LabelError(f"{where}: end_s {end_s:g} is not after start_s {start_s:g}")
        complexity = _integer(row["complexity"], range(n_classes), where, "complexity")
        driving = _integer(row["driving"], range(2), where, "driving")
        if complexity is not None and driving is None:
            raise LabelError(f"{where}: driving (0 or 1) is required where complexity is given")
        key = (video, start_s, end_s)
        if key in seen:
            raise LabelError(
                f"{where}: duplicates line {seen[key]} ({video} {start_s:g}..{end_s:g} s)"
            )
        seen[key] = reader.line_num
        rows.append(SegmentLabel(video, start_s, end_s, complexity, driving, reader.line_num))
    by_video: dict[str, list[SegmentLabel]] = {}
    for label in rows:
        by_video.setdefault(label.video, []).append(label)
    for labels in by_video.values():
        labels.sort(key=lambda s: s.start_s)
        for a, b in zip(labels, labels[1:]):
            if b.start_s < a.end_s - 1e-9:
                raise LabelError(
                    f"{path}:{b.line}: {b.video} {b.start_s:g}..{b.end_s:g} s overlaps line "
                    f"{a.line} ({a.start_s:g}..{a.end_s:g} s)"
                )
    return rows


def segment_windows(
    duration_s: float, segment_s: float = SEGMENT_S, tolerance_s: float = 0.1
) -> list[tuple[float, float]]:
    """The whole ``segment_s`` windows of a video of ``duration_s`` (a 39.95 s video has 10)."""
    n = int(math.floor((duration_s + tolerance_s) / segment_s))
    return [(k * segment_s, (k + 1) * segment_s) for k in range(max(n, 0))]


def write_template(
    bdd_root: str | os.PathLike[str] | None,
    out: str | os.PathLike[str],
    segment_s: float = SEGMENT_S,
    splits: Sequence[str] | None = None,
    videos: str | os.PathLike[str] | None = None,
) -> tuple[int, int, list[str]]:
    """Write a labels CSV of every segment of every readable video (of a BDD100K root, or
    of a plain folder ``videos``), labels left empty.

    Returns:
        ``(videos, rows, unreadable)``: counts written and the videos skipped, with reasons.
    """
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(COLUMNS)
    n_videos, n_rows, unreadable = 0, 0, []
    found = find_sources(bdd_root=bdd_root, videos=videos)
    for video in (v for v in found if splits is None or v.split in splits):
        try:
            duration_s = probe_video(video.video_path).duration_s
        except VideoError as e:
            unreadable.append(f"{video.name}: {e}")
            continue
        windows = segment_windows(duration_s, segment_s)
        for start_s, end_s in windows:
            writer.writerow([video.name, f"{start_s:g}", f"{end_s:g}", "", ""])
        n_videos += 1
        n_rows += len(windows)
    atomic_write_text(out, buffer.getvalue())
    return n_videos, n_rows, unreadable


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add the ``template`` and ``check`` subcommands to ``sub``."""
    t = sub.add_parser("template", help="write every segment of every video, labels empty")
    where = t.add_mutually_exclusive_group(required=True)
    where.add_argument("--bdd-root", type=Path, help="BDD100K root (videos/, info/)")
    where.add_argument("--videos", type=Path, help="a plain folder of .mp4/.mov videos")
    t.add_argument("--out", type=Path, required=True, help="the labels CSV to write")
    t.add_argument("--segment-s", type=positive, default=SEGMENT_S, help="segment length [s]")
    t.add_argument("--split", action="append", help="only this split (repeatable)")
    c = sub.add_parser("check", help="validate a labels file and count its classes")
    c.add_argument("--labels", type=Path, required=True, help="the labels CSV to check")
    known = c.add_mutually_exclusive_group()
    known.add_argument("--bdd-root", type=Path, help="also require every video to exist here")
    known.add_argument("--videos", type=Path, help="or in this plain folder of videos")


def run_command(args: argparse.Namespace) -> int:
    """Run the ``template`` or ``check`` subcommand that :func:`add_commands` parsed.

    Raises:
        UsageError: a root that is no BDD100K tree, or a labels file that is unreadable or
            fails a check (the message names the file and line).
    """
    try:
        if args.command == "template":
            n_videos, n_rows, unreadable = write_template(
                args.bdd_root, args.out, args.segment_s, args.split, args.videos
            )
        else:
            videos = None
            if args.bdd_root is not None or args.videos is not None:
                found = find_sources(bdd_root=args.bdd_root, videos=args.videos)
                videos = {v.name for v in found}
            labels = read_labels(args.labels, videos)
    except (ValueError, OSError) as e:  # LabelError and BDDFormatError are ValueErrors
        raise UsageError(str(e)) from None
    if args.command == "template":
        for line in unreadable:
            print(f"skipped {line}")
        print(f"{n_rows} segments of {n_videos} videos; wrote {args.out}")
        return 0 if n_videos else 1
    counts = Counter(s.complexity for s in labels)
    shown = ", ".join(f"{k}: {counts[k]}" for k in sorted(k for k in counts if k is not None))
    print(
        f"{args.labels}: {len(labels)} segments of {len({s.video for s in labels})} videos, "
        f"{counts[None]} unlabelled; complexity {shown or 'none'}"
    )
    return 0


__all__ = [
    "N_LEVELS",
    "COLUMNS",
    "LabelError",
    "SegmentLabel",
    "add_commands",
    "read_labels",
    "run_command",
    "segment_windows",
    "write_template",
]
