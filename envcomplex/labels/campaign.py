"""A labelling campaign on disk: its settings, its segments, its volunteers' logs.

``LABELS_DIR/campaign.json`` records what fixes every volunteer's queue (the video root,
the seed, the shared share, volunteers per segment, the gold file and rate, pre-ordering)
and the segments (video, start_s, end_s) found when ``serve`` last started, so that
``export``, ``agree`` and ``merge`` work without the videos. The other files:

- ``logs/<volunteer>.jsonl``: the answers (:mod:`envcomplex.labels.log`);
- ``practice/<volunteer>.jsonl``: practice answers, kept apart and never merged;
- ``review/lead.jsonl``: the final levels the lead set in the review view, which win in
  ``merge``;
- ``gold.csv`` and ``practice.csv``: copies of the lead's files of known levels.

Serving the same folder again with other settings is refused: it would change every
volunteer's order under their feet.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

from envcomplex.data.labels import read_labels
from envcomplex.io import atomic_write_json
from envcomplex.jobs import differences
from envcomplex.labels.log import VolunteerLog, volunteers
from envcomplex.labels.segments import Catalogue, segment_id

CAMPAIGN_FILE = "campaign.json"
GOLD_FILE = "gold.csv"  # the copy of the lead's gold labels that the campaign uses
PRACTICE_FILE = "practice.csv"


@dataclass(frozen=True)
class CampaignSettings:
    """What fixes every volunteer's queue.

    Attributes:
        root: the resolved video root.
        seed: the campaign seed (shared segments, each volunteer's order).
        shared: the share of segments every volunteer labels, in [0, 1].
        predict: ``predict``'s output folder for pre-ordering by uncertainty, or None.
        per_segment: K, how many volunteers label each other segment (0: every volunteer
            may label every segment, as campaigns made before K existed do).
        gold_sha256: the SHA-256 of the lead's gold labels file (None: no gold).
        gold_rate: the share of each volunteer's segments that are gold.
    """

    root: str
    seed: int = 0
    shared: float = 0.2
    predict: str | None = None
    per_segment: int = 0
    gold_sha256: str | None = None
    gold_rate: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.shared <= 1.0:
            raise ValueError(f"shared must be in [0, 1], got {self.shared!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an int >= 0, got {self.seed!r}")
        k = self.per_segment
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise ValueError(f"per_segment must be an int >= 0, got {k!r}")
        if not 0.0 <= self.gold_rate < 1.0:
            raise ValueError(f"gold_rate must be in [0, 1), got {self.gold_rate!r}")


def save_campaign(labels_dir: Path, settings: CampaignSettings, catalogue: Catalogue) -> None:
    """Write ``campaign.json``; refuse a folder made with other settings.

    Raises:
        ValueError: ``labels_dir`` holds a campaign of other settings (both named).
    """
    path = Path(labels_dir) / CAMPAIGN_FILE
    if path.exists():
        changed = differences(asdict(load_settings(labels_dir)), asdict(settings))
        if changed:
            raise ValueError(
                f"{path} was made with other settings: {'; '.join(changed)}; serve it with "
                "those settings, or use another --out"
            )
    segments = [[s.video, s.start_s, s.end_s] for s in catalogue.segments]
    atomic_write_json(path, {"settings": asdict(settings), "segments": segments})


def _read(labels_dir: str | os.PathLike[str]) -> dict:
    path = Path(labels_dir) / CAMPAIGN_FILE
    try:
        data = json.loads(path.read_text())
        return {"settings": dict(data["settings"]), "segments": list(data["segments"])}
    except FileNotFoundError:
        raise ValueError(f"{path}: no campaign here (run `serve` first)") from None
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as e:
        raise ValueError(f"{path}: not a campaign file ({e})") from None


def load_settings(labels_dir: str | os.PathLike[str]) -> CampaignSettings:
    """The settings in ``campaign.json``.

    Raises:
        ValueError: the file is missing or malformed.
    """
    try:
        return CampaignSettings(**_read(labels_dir)["settings"])
    except TypeError as e:
        raise ValueError(f"{Path(labels_dir) / CAMPAIGN_FILE}: bad settings ({e})") from None


def load_segments(labels_dir: str | os.PathLike[str]) -> list[tuple[str, float, float]]:
    """The campaign's segments as ``(video, start_s, end_s)``, in catalogue order."""
    return [(str(v), float(a), float(b)) for v, a, b in _read(labels_dir)["segments"]]


def logs_dir(labels_dir: str | os.PathLike[str]) -> Path:
    return Path(labels_dir) / "logs"


def practice_dir(labels_dir: str | os.PathLike[str]) -> Path:
    return Path(labels_dir) / "practice"


def review_log(labels_dir: str | os.PathLike[str]) -> VolunteerLog:
    """The log of the final levels the lead set in the review view."""
    return VolunteerLog(Path(labels_dir) / "review", "lead")


def load_answers(labels_dir: str | os.PathLike[str]) -> dict[str, dict[str, tuple[int, int]]]:
    """Volunteer -> segment id -> ``(level, driving)``, for the campaign's segments
    (practice answers are not among them)."""
    known = {segment_id(v, a) for v, a, _ in load_segments(labels_dir)}
    folder = logs_dir(labels_dir)
    out = {}
    for name in volunteers(folder):
        labels = VolunteerLog(folder, name).state().labels
        out[name] = {sid: answer for sid, answer in labels.items() if sid in known}
    return out


def load_reviews(labels_dir: str | os.PathLike[str]) -> dict[str, tuple[int, int]]:
    """Segment id -> the ``(level, driving)`` the lead set in the review view."""
    return dict(review_log(labels_dir).state().labels)


def known_levels(
    path: str | os.PathLike[str], catalogue_ids: set[str]
) -> dict[str, tuple[int, int]]:
    """A lead's labels file (the Table III CSV) as segment id -> ``(level, driving)``,
    its labelled rows only.

    Raises:
        ValueError: the file is malformed (:func:`~envcomplex.data.labels.read_labels`), or
            names a segment the campaign does not have (file and line named).
    """
    out = {}
    for row in read_labels(path):
        if row.complexity is None:
            continue
        sid = segment_id(row.video, row.start_s)
        if sid not in catalogue_ids:
            raise ValueError(f"{path}:{row.line}: {sid} is not a segment of the campaign")
        out[sid] = (int(row.complexity), int(row.driving))
    return out


def load_gold(labels_dir: str | os.PathLike[str]) -> dict[str, tuple[int, int]]:
    """The campaign's gold levels (its copy ``gold.csv``); empty without gold."""
    path = Path(labels_dir) / GOLD_FILE
    if not path.is_file():
        return {}
    known = {segment_id(v, a) for v, a, _ in load_segments(labels_dir)}
    return known_levels(path, known)


__all__ = [
    "CAMPAIGN_FILE",
    "GOLD_FILE",
    "PRACTICE_FILE",
    "CampaignSettings",
    "known_levels",
    "load_answers",
    "load_gold",
    "load_reviews",
    "load_segments",
    "load_settings",
    "logs_dir",
    "practice_dir",
    "review_log",
    "save_campaign",
]
