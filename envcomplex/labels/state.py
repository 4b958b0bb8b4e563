"""What the labelling app's routes share, without Flask (:mod:`envcomplex.labels.app`).

- :class:`ServeOptions`: what may change between sittings without changing anyone's queue.
- :class:`CampaignState`: one campaign's segments, options, assigner and strips, opened
  once per app; a segment's payload and a volunteer's progress.
- :class:`BadRequest`: a request the app refuses, with its status.
- :func:`trace`: a segment's speed and accelerations.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from envcomplex.data.tracks import DynamicsTrack, read_track
from envcomplex.labels.assign import Assigner
from envcomplex.labels.campaign import CampaignSettings, load_gold, logs_dir
from envcomplex.labels.levels import N_LEVELS
from envcomplex.labels.log import VolunteerLog, volunteer_name, volunteers
from envcomplex.labels.segments import Catalogue, Segment
from envcomplex.labels.strips import StripCache

STATIC_DIR = Path(__file__).with_name("static")
TRACE_HZ = 10.0  # samples per second of the speed/acceleration trace
AHEAD = 4  # segments of each tab's queue whose strips are rendered ahead


@lru_cache(maxsize=64)
def _track(path: Path) -> DynamicsTrack:
    return read_track(path)


def trace(segment: Segment) -> dict[str, Any] | None:
    """Speed [m/s] and longitudinal/lateral acceleration [m/s²] over the segment at
    :data:`TRACE_HZ`, or None without a usable info file or dynamics CSV."""
    if segment.dynamics_path is None:
        return None
    try:
        values = _track(segment.dynamics_path).window(segment.start_s, segment.end_s, TRACE_HZ)
    except ValueError:  # DynamicsError: unusable, or not covering the segment
        return None
    return {
        "rate_hz": TRACE_HZ,
        "a_x": values[:, 0].round(3).tolist(),
        "speed": values[:, 1].round(3).tolist(),
        "a_y": values[:, 2].round(3).tolist(),
    }


class BadRequest(Exception):
    """A request the app refuses: ``status`` and the message, maybe with the progress."""

    def __init__(self, status: int, message: str, progress: dict | None = None) -> None:
        super().__init__(message)
        self.status = status
        self.progress = progress


@dataclass
class ServeOptions:
    """What may change between sittings without changing anyone's queue.

    Attributes:
        token: the volunteers' token (None: none needed, on loopback).
        lead_token: the lead's token for ``/status`` and ``/review``.
        min_watch_s: the least time a segment is shown before it may be labelled [s].
        practice: segment id -> ``(level, driving)`` of the practice set.
        uncertainty: segment id -> entropy, for most-uncertain-first orders.
        strip_workers: threads rendering strips.
    """

    token: str | None = None
    lead_token: str | None = None
    min_watch_s: float = 4.0
    practice: dict[str, tuple[int, int]] = field(default_factory=dict)
    uncertainty: dict[str, float] | None = None
    strip_workers: int = 2


@dataclass
class CampaignState:
    """What every route of one campaign's app shares: its segments, logs, assigner, strips.

    Attributes:
        catalogue: the campaign's segments; only its videos are served.
        by_id: segment id -> segment, over the whole catalogue.
        labels_dir: LABELS_DIR: the logs, the cache, the campaign's files.
        options: the serving options.
        gold: segment id -> ``(level, driving)`` of the lead's known levels.
        practice: the practice set, less the segments not in the catalogue.
        ids: the segments to label, in catalogue order (practice ones left out).
        assigner: picks and leases each tab's next segment.
        strips: renders and keeps the keyframe strips.
        allowed_videos: the resolved paths of the catalogue's videos.
        status_cache: the lead's latest status figures and when they were computed.
    """

    catalogue: Catalogue
    by_id: dict[str, Segment]
    labels_dir: Path
    options: ServeOptions
    gold: dict[str, tuple[int, int]]
    practice: dict[str, tuple[int, int]]
    ids: list[str]
    assigner: Assigner
    strips: StripCache
    allowed_videos: set[Path]
    status_cache: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def open(
        cls,
        catalogue: Catalogue,
        labels_dir: Path,
        settings: CampaignSettings,
        options: ServeOptions,
        strips: StripCache | None,
    ) -> CampaignState:
        """The state of a campaign, its assigner brought up to date with every log."""
        by_id = dict(catalogue.by_id)
        gold = load_gold(labels_dir)
        practice = {s: a for s, a in options.practice.items() if s in by_id}
        ids = [s.id for s in catalogue.segments if s.id not in practice]
        assigner = Assigner(
            ids,
            seed=settings.seed,
            shared=settings.shared,
            per_segment=settings.per_segment,
            gold=sorted(gold),
            gold_rate=settings.gold_rate,
            uncertainty=options.uncertainty,
            min_watch_s=options.min_watch_s,
        )
        for name in volunteers(logs_dir(labels_dir)):
            assigner.update(name, VolunteerLog(logs_dir(labels_dir), name).state())
        return cls(
            catalogue=catalogue,
            by_id=by_id,
            labels_dir=labels_dir,
            options=options,
            gold=gold,
            practice=practice,
            ids=ids,
            assigner=assigner,
            strips=strips or StripCache(labels_dir / "cache" / "strips", options.strip_workers),
            allowed_videos={s.video_path.resolve() for s in catalogue.segments},
        )

    def volunteer(self, value: object) -> tuple[VolunteerLog, str]:
        """The log of the volunteer named ``value``, and the name; a 400 for a bad name."""
        try:
            name = volunteer_name(value)
        except ValueError as e:
            raise BadRequest(400, str(e)) from None
        return VolunteerLog(logs_dir(self.labels_dir), name), name

    def segment(self, value: object, known: Mapping[str, object]) -> Segment:
        """The segment ``value`` names, if it is one of ``known``; a 404 otherwise."""
        if not isinstance(value, str) or value not in known:
            raise BadRequest(404, f"unknown segment {value!r}")
        return self.by_id[value]

    def payload(self, segment: Segment) -> dict[str, Any]:
        """What a page needs to show a segment (never its predicted level, nor if it is gold)."""
        relative = segment.video_path.relative_to(self.catalogue.root).as_posix()
        return {
            "id": segment.id,
            "video": segment.video,
            "start_s": segment.start_s,
            "end_s": segment.end_s,
            "video_url": "/video/" + relative,
            "has_trace": segment.dynamics_path is not None,
        }

    def progress(self, volunteer: VolunteerLog, tab: str | None, prefer: str | None = None) -> dict:
        """The volunteer's counts and next segment in ``tab`` (``prefer`` first if unlabelled),
        leasing it to the tab and rendering the strips of the next :data:`AHEAD` ahead."""
        by_id, state = self.by_id, volunteer.state()
        queue = self.assigner.queue(volunteer.volunteer, state, tab)
        if prefer is not None and prefer not in state.labels:
            queue = [prefer] + [s for s in queue if s != prefer]
        head = queue[0] if queue else None
        self.assigner.lease(volunteer.volunteer, tab, head)
        self.strips.request([by_id[s] for s in queue[:AHEAD]])
        counts = [0] * N_LEVELS
        for level, _ in state.labels.values():
            counts[level] += 1
        return {
            "volunteer": volunteer.volunteer,
            "tab": tab,
            "labelled": len(state.labels),
            "skipped": len(state.skipped),
            "remaining": len(queue),
            "total": len(state.labels) + len(queue),
            "counts": counts,
            "can_undo": state.latest(tab) is not None,
            "next": self.payload(by_id[head]) if head else None,
            "upcoming_segment": self.payload(by_id[queue[1]]) if len(queue) > 1 else None,
            "min_watch_s": self.options.min_watch_s,
        }


__all__ = [
    "AHEAD",
    "STATIC_DIR",
    "TRACE_HZ",
    "BadRequest",
    "CampaignState",
    "ServeOptions",
    "trace",
]
