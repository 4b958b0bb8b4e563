"""The routes of the labelling app (:mod:`envcomplex.labels.app`), registered by concern.

- :func:`register_guards`: the error handlers (``{"error": ...}`` bodies) and the tokens.
- :func:`register_volunteer_pages`: the volunteers' page and its settings (``/api/levels``).
- :func:`register_labelling`: a volunteer's session, answers and the answers given.
- :func:`register_practice`: the practice set, whose answers go to a log apart.
- :func:`register_media`: keyframe strips, dynamics traces and videos.
- :func:`register_lead`: the lead's status and review pages and their API.
- :func:`register_routes`: all of the above, as :func:`~envcomplex.labels.app.create_app` does.

Every function but the first takes the app and the
:class:`~envcomplex.labels.state.CampaignState` its routes share.
"""

from __future__ import annotations

import hmac
import logging
import time
from typing import Any

from flask import Flask, jsonify, request, send_file
from werkzeug.exceptions import HTTPException

from envcomplex.io import json_safe
from envcomplex.labels.assign import AnswerRefused
from envcomplex.labels.campaign import logs_dir, practice_dir, review_log
from envcomplex.labels.levels import GUIDANCE, KEYS, LEVEL_DEFINITIONS, NOT_DRIVING, QUESTION
from envcomplex.labels.log import VolunteerLog, check_tab, volunteers
from envcomplex.labels.merge import disputed_segments
from envcomplex.labels.state import STATIC_DIR, BadRequest, CampaignState, ServeOptions, trace

log = logging.getLogger("envcomplex.labels.app")  # the app's records keep the app's name
_STATUS_CACHE_S = 20.0  # the lead's status is recomputed at most this often [s]
_LEAD_PATHS = ("/status", "/review", "/api/status", "/api/review")


def _body() -> dict[str, Any]:
    """The request's JSON object; a 400 for anything else."""
    try:
        body = request.get_json(silent=True)
    except RecursionError:  # JSON nested thousands deep
        raise BadRequest(400, "the body is nested too deep") from None
    if not isinstance(body, dict):
        raise BadRequest(400, "the body must be a JSON object")
    return body


def _tab(value: object) -> str | None:
    """The checked tab id; a 400 for a bad one."""
    try:
        return check_tab(value)
    except ValueError as e:
        raise BadRequest(400, str(e)) from None


def _given(name: str) -> str:
    """The token ``name`` the request carries: in the query, a header or a cookie."""
    return (
        request.args.get(name)
        or request.headers.get(f"X-Labels-{name.title()}")
        or request.cookies.get(f"labels_{name}")
        or ""
    )


def _matches(given: str, expected: str | None) -> bool:
    return expected is not None and hmac.compare_digest(given.encode(), expected.encode())


def register_guards(app: Flask, options: ServeOptions) -> None:
    """Errors as ``{"error": ...}`` (never a traceback), and the tokens every request needs."""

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

    @app.before_request
    def _check_tokens():
        if request.path.startswith(_LEAD_PATHS):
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


def register_volunteer_pages(app: Flask, campaign: CampaignState) -> None:
    """The volunteers' page, and what it shows before the first segment."""
    options = campaign.options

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
            segments=len(campaign.ids),
            question=QUESTION,
            guidance=GUIDANCE,
            not_driving=NOT_DRIVING,
            keys=[list(k) for k in KEYS],
            min_watch_s=options.min_watch_s,
            practice=len(campaign.practice),
        )


def register_labelling(app: Flask, campaign: CampaignState) -> None:
    """A volunteer's session in a tab, the answers (labels, skips, undos) and the answers given."""
    by_id, practice, assigner = campaign.by_id, campaign.practice, campaign.assigner

    @app.post("/api/session")
    def session():
        body = _body()
        volunteer, _ = campaign.volunteer(body.get("volunteer"))
        tab = _tab(body.get("tab"))
        progress = campaign.progress(volunteer, tab)
        done = VolunteerLog(practice_dir(campaign.labels_dir), volunteer.volunteer).state()
        progress["new"] = progress["labelled"] == 0 and progress["skipped"] == 0
        progress["practice"] = {
            "total": len(practice),
            "done": len(set(done.labels) & set(practice)),
        }
        return jsonify(progress)

    @app.post("/api/answer")
    def answer():
        body = _body()
        volunteer, name = campaign.volunteer(body.get("volunteer"))
        tab = _tab(body.get("tab"))
        event, undone = body.get("event"), None
        if event in ("label", "skip"):
            campaign.segment(body.get("segment"), by_id)
            if body["segment"] in practice:
                raise BadRequest(400, f"{body['segment']} is a practice segment")
        state = volunteer.state()
        if event == "undo":
            latest = state.latest(tab)
            if latest is None:
                raise BadRequest(
                    409, "nothing to undo in this tab", campaign.progress(volunteer, tab)
                )
            undone = latest["segment"]
        try:
            assigner.check_answer(name, state, body)
            volunteer.append({**body, "tab": tab})
        except AnswerRefused as e:
            raise BadRequest(e.status, str(e), campaign.progress(volunteer, tab)) from None
        except ValueError as e:
            raise BadRequest(400, str(e)) from None
        assigner.update(name, volunteer.state())
        return jsonify(campaign.progress(volunteer, tab, prefer=undone))

    @app.get("/api/answers")
    def answers():
        volunteer, _ = campaign.volunteer(request.args.get("volunteer"))
        state = volunteer.state()
        when = {e["segment"]: e.get("t") for e in state.history if e["event"] == "label"}
        rows = [
            {**campaign.payload(by_id[s]), "level": level, "driving": driving, "t": when.get(s)}
            for s, (level, driving) in state.labels.items()
            if s in by_id
        ]
        rows.sort(key=lambda r: -(r["t"] or 0))
        return jsonify(answers=rows)


def register_practice(app: Flask, campaign: CampaignState) -> None:
    """The practice set: each answer is told the known level, and kept in a log apart."""
    by_id, practice = campaign.by_id, campaign.practice

    @app.post("/api/practice")
    def practice_answer():
        body = _body()
        volunteer, _ = campaign.volunteer(body.get("volunteer"))
        tab = _tab(body.get("tab"))
        log_ = VolunteerLog(practice_dir(campaign.labels_dir), volunteer.volunteer)
        reply: dict[str, Any] = {}
        if body.get("segment") is not None:
            segment = campaign.segment(body.get("segment"), practice)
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
                     next=campaign.payload(by_id[todo[0]]) if todo else None)  # fmt: skip
        return jsonify(reply)


def register_media(app: Flask, campaign: CampaignState) -> None:
    """A segment's keyframe strip (202 while it is rendered) and trace, and the videos."""
    by_id, root = campaign.by_id, campaign.catalogue.root

    @app.get("/api/strip")
    def strip():
        sid = request.args.get("segment", "")
        segment = campaign.segment(sid, by_id)
        found = campaign.strips.get(segment)
        if found is None:
            return jsonify(pending=True, retry_ms=250), 202
        if isinstance(found, str):
            raise BadRequest(404, found)
        response = app.response_class(found, mimetype="image/jpeg")
        response.headers["Cache-Control"] = "private, max-age=3600"
        return response

    @app.get("/api/trace")
    def trace_of():
        return jsonify(trace=trace(campaign.segment(request.args.get("segment", ""), by_id)))

    @app.get("/video/<path:relative>")
    def video(relative: str):
        parts = relative.split("/")
        bad = relative.startswith("/") or "\\" in relative or "\x00" in relative
        if bad or any(p in ("", ".", "..") for p in parts):
            raise BadRequest(404, "no such video")
        path = (root / relative).resolve()
        if not path.is_relative_to(root) or path not in campaign.allowed_videos:
            raise BadRequest(404, "no such video")
        return send_file(path, mimetype="video/mp4", conditional=True, max_age=3600)


def register_lead(app: Flask, campaign: CampaignState) -> None:
    """The lead's pages (behind the lead's token): the campaign's status, and the review of
    the segments whose levels differ by 2 or more."""
    by_id, labels_dir, status_cache = campaign.by_id, campaign.labels_dir, campaign.status_cache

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
            figures = campaign_status(labels_dir, campaign.assigner, campaign.gold)
            status_cache["figures"] = json_safe(figures)
            status_cache["at"] = time.monotonic()
        return jsonify(status_cache["figures"])

    @app.get("/api/review")
    def review_list():
        folder = logs_dir(labels_dir)
        answers_ = {n: dict(VolunteerLog(folder, n).state().labels) for n in volunteers(folder)}
        reviews = review_log(labels_dir).state().labels
        rows = [
            {
                **campaign.payload(by_id[d["segment"]]),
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
        segment = campaign.segment(body.get("segment"), by_id)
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


def register_routes(app: Flask, campaign: CampaignState) -> None:
    """Every route, handler and check of the labelling app, in the order above."""
    register_guards(app, campaign.options)
    register_volunteer_pages(app, campaign)
    register_labelling(app, campaign)
    register_practice(app, campaign)
    register_media(app, campaign)
    register_lead(app, campaign)


__all__ = [
    "register_guards",
    "register_labelling",
    "register_lead",
    "register_media",
    "register_practice",
    "register_routes",
    "register_volunteer_pages",
]
