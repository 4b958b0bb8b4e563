"""A labelling campaign on disk: its settings, its segments, its volunteers' logs.

``LABELS_DIR/campaign.json`` records the video root, the seed, the shared share and the
segments (video, start_s, end_s) found when ``serve`` last started, so that ``export``,
``agree`` and ``merge`` work without the videos. ``LABELS_DIR/logs/<volunteer>.jsonl``
are the answers (:mod:`envcomplex.labels.log`). Serving the same folder again with other
settings is refused: it would change every volunteer's order under their feet.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

from envcomplex.io import atomic_write_json
from envcomplex.labels.log import VolunteerLog, volunteers
from envcomplex.labels.segments import Catalogue, segment_id

CAMPAIGN_FILE = "campaign.json"


@dataclass(frozen=True)
class CampaignSettings:
    """What fixes every volunteer's order.

    Attributes:
        root: the resolved video root.
        seed: the campaign seed (shared segments, each volunteer's order).
        shared: the share of segments every volunteer labels, in [0, 1].
        predict: ``predict``'s output folder for pre-ordering by uncertainty, or None.
    """

    root: str
    seed: int = 0
    shared: float = 0.2
    predict: str | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.shared <= 1.0:
            raise ValueError(f"shared must be in [0, 1], got {self.shared!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an int >= 0, got {self.seed!r}")


def save_campaign(labels_dir: Path, settings: CampaignSettings, catalogue: Catalogue) -> None:
    """Write ``campaign.json``; refuse a folder made with other settings.

    Raises:
        ValueError: ``labels_dir`` holds a campaign of other settings (both named).
    """
    path = Path(labels_dir) / CAMPAIGN_FILE
    if path.exists():
        before = load_settings(labels_dir)
        if before != settings:
            raise ValueError(
                f"{path} was made with {asdict(before)}, not {asdict(settings)}: "
                "serve it with those settings, or use another --out"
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


def load_answers(labels_dir: str | os.PathLike[str]) -> dict[str, dict[str, tuple[int, int]]]:
    """Volunteer -> segment id -> ``(level, driving)``, for the campaign's segments."""
    known = {segment_id(v, a) for v, a, _ in load_segments(labels_dir)}
    folder = logs_dir(labels_dir)
    out = {}
    for name in volunteers(folder):
        labels = VolunteerLog(folder, name).state().labels
        out[name] = {sid: answer for sid, answer in labels.items() if sid in known}
    return out


__all__ = [
    "CAMPAIGN_FILE",
    "CampaignSettings",
    "load_answers",
    "load_segments",
    "load_settings",
    "logs_dir",
    "save_campaign",
]
