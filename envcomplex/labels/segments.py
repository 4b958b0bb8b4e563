"""The segments of a labelling campaign and the order each volunteer sees them in.

A :class:`Catalogue` lists every whole 4 s segment of every readable video under one root:
a BDD100K root (``videos/<split>/...``, with info files where they exist) or a plain
folder of ``.mp4``/``.mov`` files (searched recursively), each with its dynamics file where
it has one (:mod:`envcomplex.data.sources`). A video whose real path leaves
the root (a symlink out) is skipped, with the reason, and never served.

:func:`volunteer_order` gives each volunteer a seeded random order of their own. The
shared segments (a fixed ``shared`` share, drawn once with the campaign seed) come first,
so every volunteer labels them and agreement can be measured; the rest follow, either in
the volunteer's random order or, with pre-ordering, most uncertain first (the entropy of
``predict``'s p0..p4; ties and unscored segments in the volunteer's random order).
"""

from __future__ import annotations

import csv
import hashlib
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from envcomplex.data.keyframes import VideoError, probe_video
from envcomplex.data.labels import SEGMENT_S, segment_windows
from envcomplex.data.sources import find_sources


@dataclass(frozen=True)
class Segment:
    """One 4 s segment; ``id`` is ``<video>@<start_s>`` (unique in a campaign).
    ``dynamics_path`` is its video's info file or dynamics CSV, or None."""

    video: str
    start_s: float
    end_s: float
    video_path: Path
    dynamics_path: Path | None

    @property
    def id(self) -> str:
        return segment_id(self.video, self.start_s)


def segment_id(video: str, start_s: float) -> str:
    """The id of the segment of ``video`` starting at ``start_s`` seconds."""
    return f"{video}@{start_s:g}"


def _inside(path: Path, root: Path) -> bool:
    return path.resolve().is_relative_to(root)


@dataclass(frozen=True)
class Catalogue:
    """Every segment under ``root``, in video then time order.

    Attributes:
        root: the resolved root folder; nothing outside it is served.
        segments: the segments; ``by_id`` finds one by :attr:`Segment.id`.
        skipped: ``"<video>: <reason>"`` for each video left out.
    """

    root: Path
    segments: tuple[Segment, ...]
    skipped: tuple[str, ...]

    @property
    def by_id(self) -> Mapping[str, Segment]:
        return {s.id: s for s in self.segments}

    @property
    def videos(self) -> Mapping[str, Path]:
        """Video name -> path, for the videos that have segments."""
        return {s.video: s.video_path for s in self.segments}

    @classmethod
    def from_root(cls, root: str | os.PathLike[str], segment_s: float = SEGMENT_S) -> Catalogue:
        """The catalogue of a BDD100K root (one with ``videos/``) or a plain folder.

        Raises:
            ValueError: ``root`` is not a folder, or two videos share a name.
        """
        root = Path(root).resolve()
        if not root.is_dir():
            raise ValueError(f"{root}: not a folder")
        layout = {"bdd_root" if (root / "videos").is_dir() else "videos": root}
        found = [(s.name, s.video_path, s.dynamics_path) for s in find_sources(**layout)]
        segments, skipped = [], []
        for name, path, info in found:
            if not _inside(path, root):
                skipped.append(f"{name}: {path} leads out of the root {root}")
                continue
            if info is not None and not _inside(info, root):
                info = None
            try:
                duration_s = probe_video(path).duration_s
            except VideoError as e:
                skipped.append(f"{name}: {e}")
                continue
            windows = segment_windows(duration_s, segment_s)
            if not windows:
                skipped.append(f"{name}: {duration_s:.2f} s, shorter than one segment")
            segments += [Segment(name, a, b, path, info) for a, b in windows]
        return cls(root, tuple(segments), tuple(skipped))


def seeded_rng(seed: int, *words: str) -> np.random.Generator:
    """A generator seeded by the campaign seed and ``words`` (a volunteer's name, a purpose)."""
    digest = hashlib.sha256("\0".join([str(seed), *words]).encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "little"))


def shared_ids(ids: Sequence[str], share: float, seed: int) -> list[str]:
    """The ``share`` of ``ids`` every volunteer labels (at least one where share > 0)."""
    if not 0.0 <= share <= 1.0:
        raise ValueError(f"shared share must be in [0, 1], got {share!r}")
    n = min(len(ids), math.ceil(share * len(ids)))
    picked = seeded_rng(seed, "shared").permutation(len(ids))[:n]
    return [ids[i] for i in sorted(picked)]


def entropy_by_segment(predict_dir: str | os.PathLike[str]) -> dict[str, float]:
    """The entropy [nats] of p0..p4 of each segment in ``predict_dir/<video>/segments.csv``.

    Raises:
        ValueError: a segments.csv lacks a column or holds a bad number (file and line named).
    """
    scores: dict[str, float] = {}
    for path in sorted(Path(predict_dir).glob("*/segments.csv")):
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            needed = ["start_s", *(f"p{k}" for k in range(5))]
            absent = [c for c in needed if c not in (reader.fieldnames or [])]
            if absent:
                raise ValueError(f"{path}: missing column(s) {absent}")
            for row in reader:
                try:
                    start_s = float(row["start_s"])
                    p = np.array([float(row[f"p{k}"]) for k in range(5)])
                except (TypeError, ValueError):
                    raise ValueError(f"{path}:{reader.line_num}: not a number") from None
                scores[segment_id(path.parent.name, start_s)] = float(entropy(p))
    return scores


def entropy(probs: np.ndarray) -> np.ndarray:
    """The entropy [nats] of class probabilities over the last axis: what most-uncertain-first
    orders rank by (0 for a sure prediction, ln 5 for a uniform one).

    Example:
        >>> np.round(entropy([np.full(5, 0.2), np.eye(5)[0]]), 4).tolist()
        [1.6094, 0.0]
    """
    p = np.clip(np.asarray(probs, dtype=np.float64), 1e-12, 1.0)
    return -(p * np.log(p)).sum(axis=-1)


def volunteer_order(
    ids: Sequence[str],
    volunteer: str,
    seed: int,
    shared: float,
    uncertainty: Mapping[str, float] | None = None,
) -> list[str]:
    """The order ``volunteer`` sees ``ids`` in: shared ones first, then the rest.

    The same (ids, volunteer, seed, shared, uncertainty) always give the same order.
    """
    common = set(shared_ids(ids, shared, seed))
    rng = seeded_rng(seed, "volunteer", volunteer)
    rank = {sid: r for r, sid in enumerate(ids[i] for i in rng.permutation(len(ids)))}
    first = sorted(common, key=rank.__getitem__)
    rest = [sid for sid in ids if sid not in common]
    if uncertainty:
        rest.sort(key=lambda sid: (-uncertainty.get(sid, -1.0), rank[sid]))
    else:
        rest.sort(key=rank.__getitem__)
    return first + rest


__all__ = [
    "Catalogue",
    "Segment",
    "entropy",
    "entropy_by_segment",
    "seeded_rng",
    "segment_id",
    "shared_ids",
    "volunteer_order",
]
