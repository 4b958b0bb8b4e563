"""The labelling web app (Flask): the volunteers' page, the lead's pages, a JSON API, media.

Volunteers (``/``): ``POST /api/session`` ``{volunteer, tab}`` opens or resumes a volunteer
in one browser tab; ``POST /api/answer`` ``{volunteer, tab, event, segment, level, driving,
change}`` appends a label, skip or undo to the volunteer's log and returns the next segment
(:mod:`envcomplex.labels.assign` picks it and leases it to the tab); ``POST /api/practice``
the practice set, whose answers go to a log apart; ``GET /api/answers`` the volunteer's
answers (to review or change one); ``GET /api/strip`` a segment's keyframe strip, 202 while
it is rendered (:mod:`envcomplex.labels.strips`), so the page asks again and nothing queues
behind a decode; ``GET /api/trace`` its speed and accelerations; ``GET /video/<path>`` a
video, with HTTP Range support. The predicted level is never sent, nor which segments are
gold.

The lead (``/status``, ``/review``, behind the lead's token, which ``serve`` prints): the
campaign's progress (:mod:`envcomplex.labels.status`), and the segments whose levels differ by
2 or more, each to watch and give a final level (``POST /api/review``), which wins in
``merge``.

Every request is checked: an unknown volunteer name, segment, tab or event, a level outside
0..4, a body that is not a JSON object (or nested too deep), an answer from a stale tab or
before the minimum watching time is a 4xx with ``{"error": ...}``, and the log is untouched.
Only the catalogue's videos are served, by their path under the root: ``..``, absolute paths,
NUL bytes and symlinks leading out of the root are refused. With a token, every request must
carry it (``?token=`` once, then a cookie, or the ``X-Labels-Token`` header).
"""

from __future__ import annotations

import hmac
import logging
import re
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from envcomplex.data.tracks import DynamicsTrack, read_track
from envcomplex.io import json_safe
from envcomplex.labels.assign import AnswerRefused, Assigner
from envcomplex.labels.campaign import (
    CampaignSettings,
    load_gold,
    logs_dir,
    practice_dir,
    review_log,
)
from envcomplex.labels.levels import (
    GUIDANCE,
    KEYS,
    LEVEL_DEFINITIONS,
    N_LEVELS,
    NOT_DRIVING,
    QUESTION,
)
from envcomplex.labels.log import VolunteerLog, check_tab, volunteer_name, volunteers
from envcomplex.labels.merge import disputed_segments
from envcomplex.labels.segments import Catalogue, Segment
from envcomplex.labels.strips import StripCache

log = logging.getLogger(__name__)
STATIC_DIR = Path(__file__).with_name("static")
TRACE_HZ = 10.0  # samples per second of the speed/acceleration trace
AHEAD = 4  # segments of each tab's queue whose strips are rendered ahead
_STATUS_CACHE_S = 20.0  # the lead's status is recomputed at most this often [s]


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


def create_app(
    catalogue: Catalogue,
    labels_dir: str | Path,
    settings: CampaignSettings,
    options: ServeOptions | None = None,
    strips: StripCache | None = None,
):
    """The Flask app of one campaign (serve it with a threaded WSGI server)."""
    from flask import Flask, jsonify, request, send_file
    from werkzeug.exceptions import HTTPException

    options = options or ServeOptions()
    labels_dir = Path(labels_dir)
    by_id = catalogue.by_id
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
    strips = strips or StripCache(labels_dir / "cache" / "strips", options.strip_workers)
    allowed_videos = {s.video_path.resolve() for s in catalogue.segments}
    status_cache: dict[str, Any] = {}
    app = Flask(__name__, static_folder=str(STATIC_DIR), static_url_path="/static")
    app.config["MAX_CONTENT_LENGTH"] = 16 * 1024  # answers are tiny
    app.url_map.merge_slashes = False  # "/video//etc/x" reaches the check, not a redirect
    app.config["campaign"] = {"assigner": assigner, "strips": strips}

    # -- errors and tokens ---------------------------------------------------------------

    @app.errorhandler(BadRequest)
    def _bad(e: BadRequest):
        body = {"error": str(e)}
        if e.progress is not None:
            body["progress"] = e.progress
        return jsonify(body), e.status

    @app.errorhandler(HTTPException)
    def _http(e: HTTPException):
        return jsonify(error=e.description), e.code

    @app.errorhandler(Exception)
    def _internal(e: Exception):  # a bug: logged here, never a traceback to the page
        log.exception("internal error on %s", request.path)
        return jsonify(error=f"internal error ({type(e).__name__}); the server logged it"), 500

    def _given(name: str) -> str:
        return (
            request.args.get(name)
            or request.headers.get(f"X-Labels-{name.title()}")
            or request.cookies.get(f"labels_{name}")
            or ""
        )

    def _matches(given: str, expected: str | None) -> bool:
        return expected is not None and hmac.compare_digest(given.encode(), expected.encode())

    lead_paths = ("/status", "/review", "/api/status", "/api/review")

    @app.before_request
    def _check_tokens():
        if request.path.startswith(lead_paths):
            if not _matches(_given("lead"), options.lead_token):
                raise BadRequest(403, "the lead's token is required (open the URL serve printed)")
        elif options.token is not None and not _matches(_given("token"), options.token):
            raise BadRequest(403, "a valid token is required (open the URL serve printed)")

    @app.after_request
    def _remember_tokens(response):
        for name, value in (("token", options.token), ("lead", options.lead_token)):
            if value is not None and request.args.get(name) == value:
                response.set_cookie(f"labels_{name}", value, httponly=True, samesite="Strict")
        response.headers["X-Content-Type-Options"] = "nosniff"
        return response

    # -- pieces --------------------------------------------------------------------------

    def _body() -> dict[str, Any]:
        try:
            body = request.get_json(silent=True)
        except RecursionError:  # JSON nested thousands deep
            raise BadRequest(400, "the body is nested too deep") from None
        if not isinstance(body, dict):
            raise BadRequest(400, "the body must be a JSON object")
        return body

    def _who(value: object) -> tuple[VolunteerLog, str]:
        try:
            name = volunteer_name(value)
        except ValueError as e:
            raise BadRequest(400, str(e)) from None
        return VolunteerLog(logs_dir(labels_dir), name), name

    def _tab(value: object) -> str | None:
        try:
            return check_tab(value)
        except ValueError as e:
            raise BadRequest(400, str(e)) from None

    def _segment(value: object, known: dict) -> Segment:
        if not isinstance(value, str) or value not in known:
            raise BadRequest(404, f"unknown segment {value!r}")
        return by_id[value]

    def _payload(segment: Segment) -> dict[str, Any]:
        relative = segment.video_path.relative_to(catalogue.root).as_posix()
        return {
            "id": segment.id,
            "video": segment.video,
            "start_s": segment.start_s,
            "end_s": segment.end_s,
            "video_url": "/video/" + relative,
            "has_trace": segment.dynamics_path is not None,
        }

    def _progress(volunteer: VolunteerLog, tab: str | None, prefer: str | None = None) -> dict:
        state = volunteer.state()
        queue = assigner.queue(volunteer.volunteer, state, tab)
        if prefer is not None and prefer not in state.labels:
            queue = [prefer] + [s for s in queue if s != prefer]
        head = queue[0] if queue else None
        assigner.lease(volunteer.volunteer, tab, head)
        strips.request([by_id[s] for s in queue[:AHEAD]])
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
            "next": _payload(by_id[head]) if head else None,
            "upcoming_segment": _payload(by_id[queue[1]]) if len(queue) > 1 else None,
            "min_watch_s": options.min_watch_s,
        }

    def _digits(name: str, low: int, high: int) -> int:
        text = request.args.get(name, "")
        if not re.fullmatch(r"[0-9]{1,4}", text) or not low <= int(text) <= high:
            raise BadRequest(400, f"{name} must be {low}..{high}, got {text!r}")
        return int(text)

    # -- the volunteers' page ------------------------------------------------------------

    @app.get("/")
    def index():
        return send_file(STATIC_DIR / "index.html", max_age=0)

    @app.get("/favicon.ico")
    def favicon():
        return "", 204

    @app.get("/api/levels")
    def levels():
        return jsonify(
            definitions=list(LEVEL_DEFINITIONS),
            segments=len(ids),
            question=QUESTION,
            guidance=GUIDANCE,
            not_driving=NOT_DRIVING,
            keys=[list(k) for k in KEYS],
            min_watch_s=options.min_watch_s,
            practice=len(practice),
        )

    @app.post("/api/session")
    def session():
        body = _body()
        volunteer, _ = _who(body.get("volunteer"))
        tab = _tab(body.get("tab"))
        progress = _progress(volunteer, tab)
        done = VolunteerLog(practice_dir(labels_dir), volunteer.volunteer).state()
        progress["new"] = progress["labelled"] == 0 and progress["skipped"] == 0
        progress["practice"] = {
            "total": len(practice),
            "done": len(set(done.labels) & set(practice)),
        }
        return jsonify(progress)

    @app.post("/api/answer")
    def answer():
        body = _body()
        volunteer, name = _who(body.get("volunteer"))
        tab = _tab(body.get("tab"))
        event, undone = body.get("event"), None
        if event in ("label", "skip"):
            _segment(body.get("segment"), by_id)
            if body["segment"] in practice:
                raise BadRequest(400, f"{body['segment']} is a practice segment")
        state = volunteer.state()
        if event == "undo":
            latest = state.latest(tab)
            if latest is None:
                raise BadRequest(409, "nothing to undo in this tab", _progress(volunteer, tab))
            undone = latest["segment"]
        try:
            assigner.check_answer(name, state, body)
            volunteer.append({**body, "tab": tab})
        except AnswerRefused as e:
            raise BadRequest(e.status, str(e), _progress(volunteer, tab)) from None
        except ValueError as e:
            raise BadRequest(400, str(e)) from None
        assigner.update(name, volunteer.state())
        return jsonify(_progress(volunteer, tab, prefer=undone))

    @app.get("/api/answers")
    def answers():
        volunteer, _ = _who(request.args.get("volunteer"))
        state = volunteer.state()
        when = {e["segment"]: e.get("t") for e in state.history if e["event"] == "label"}
        rows = [
            {**_payload(by_id[s]), "level": level, "driving": driving, "t": when.get(s)}
            for s, (level, driving) in state.labels.items()
            if s in by_id
        ]
        rows.sort(key=lambda r: -(r["t"] or 0))
        return jsonify(answers=rows)

    @app.post("/api/practice")
    def practice_answer():
        body = _body()
        volunteer, _ = _who(body.get("volunteer"))
        tab = _tab(body.get("tab"))
        log_ = VolunteerLog(practice_dir(labels_dir), volunteer.volunteer)
        reply: dict[str, Any] = {}
        if body.get("segment") is not None:
            segment = _segment(body.get("segment"), practice)
            try:
                log_.append({**body, "event": "label", "tab": tab})
            except ValueError as e:
                raise BadRequest(400, str(e)) from None
            known, known_driving = practice[segment.id]
            reply.update(segment=segment.id, given=body["level"], known=known,
                         known_driving=known_driving)  # fmt: skip
        done = log_.state().labels
        todo = [s for s in practice if s not in done]
        reply.update(total=len(practice), done=len(practice) - len(todo),
                     next=_payload(by_id[todo[0]]) if todo else None)  # fmt: skip
        return jsonify(reply)

    @app.get("/api/strip")
    def strip():
        sid = request.args.get("segment", "")
        segment = _segment(sid, by_id)
        found = strips.get(segment)
        if found is None:
            return jsonify(pending=True, retry_ms=250), 202
        if isinstance(found, str):
            raise BadRequest(404, found)
        response = app.response_class(found, mimetype="image/jpeg")
        response.headers["Cache-Control"] = "private, max-age=3600"
        return response

    @app.get("/api/trace")
    def trace_of():
        return jsonify(trace=trace(_segment(request.args.get("segment", ""), by_id)))

    @app.get("/video/<path:relative>")
    def video(relative: str):
        parts = relative.split("/")
        bad = relative.startswith("/") or "\\" in relative or "\x00" in relative
        if bad or any(p in ("", ".", "..") for p in parts):
            raise BadRequest(404, "no such video")
        path = (catalogue.root / relative).resolve()
        if not path.is_relative_to(catalogue.root) or path not in allowed_videos:
            raise BadRequest(404, "no such video")
        return send_file(path, mimetype="video/mp4", conditional=True, max_age=3600)

    # -- the lead's pages ----------------------------------------------------------------

    @app.get("/status")
    def status_page():
        return send_file(STATIC_DIR / "status.html", max_age=0)

    @app.get("/review")
    def review_page():
        return send_file(STATIC_DIR / "review.html", max_age=0)

    @app.get("/api/status")
    def status():
        from envcomplex.labels.status import campaign_status

        if time.monotonic() - status_cache.get("at", -1e9) > _STATUS_CACHE_S:
            status_cache["figures"] = json_safe(campaign_status(labels_dir, assigner, gold))
            status_cache["at"] = time.monotonic()
        return jsonify(status_cache["figures"])

    @app.get("/api/review")
    def review_list():
        folder = logs_dir(labels_dir)
        answers_ = {n: dict(VolunteerLog(folder, n).state().labels) for n in volunteers(folder)}
        reviews = review_log(labels_dir).state().labels
        rows = [
            {
                **_payload(by_id[d["segment"]]),
                "levels": d["levels"],
                "final": reviews.get(d["segment"], (None, None))[0],
            }  # fmt: skip
            for d in disputed_segments(answers_)
            if d["segment"] in by_id
        ]
        return jsonify(segments=rows, reviewed=sum(r["final"] is not None for r in rows))

    @app.post("/api/review")
    def review_answer():
        body = _body()
        segment = _segment(body.get("segment"), by_id)
        try:
            review_log(labels_dir).append(
                {
                    "event": "label",
                    "segment": segment.id,
                    "level": body.get("level"),
                    "driving": body.get("driving", 1),
                    "change": True,
                }  # fmt: skip
            )
        except ValueError as e:
            raise BadRequest(400, str(e)) from None
        return jsonify(segment=segment.id, final=body["level"])

    return app


__all__ = ["AHEAD", "BadRequest", "ServeOptions", "create_app", "trace"]
