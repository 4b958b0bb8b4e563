"""The labelling web app (Flask): one page, a JSON API, the videos and keyframe strips.

Routes: ``/`` the page; ``POST /api/session`` ``{volunteer}`` opens or resumes a volunteer;
``POST /api/answer`` ``{volunteer, event, segment, level, driving}`` appends a label, skip
or undo to that volunteer's log and returns the next segment; ``GET /api/keyframe``
``?segment=&k=`` one keyframe of the strip (JPEG, rendered once per video in one decoding
pass and cached under ``LABELS_DIR/cache``); ``GET /video/<path>`` a video, with HTTP
Range support (browsers seek in mp4 with it). The predicted level is never sent.

Every request is checked: an unknown volunteer name, segment or event, a level outside
0..4 or a body that is not a JSON object is a 4xx with ``{"error": ...}``, and the log is
untouched. Only the catalogue's videos are served, by their path under the root: ``..``,
absolute paths and symlinks leading out of the root are refused. With a token, every
request must carry it (``?token=`` once, then a cookie, or the ``X-Labels-Token`` header).
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import threading
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache
from pathlib import Path
from typing import Any

from envcomplex.data.keyframes import KeyframeReader, VideoError
from envcomplex.data.tracks import DynamicsTrack, read_track
from envcomplex.labels.campaign import CampaignSettings, logs_dir
from envcomplex.labels.levels import LEVEL_DEFINITIONS, N_LEVELS
from envcomplex.labels.log import VolunteerLog, check_volunteer
from envcomplex.labels.segments import Catalogue, Segment, volunteer_order

STATIC_DIR = Path(__file__).with_name("static")
STRIP_WIDTH_PX = 160  # width of one keyframe of the strip
TRACE_HZ = 10.0  # samples per second of the speed/acceleration trace
_PREFETCH = 2  # segments of each volunteer's queue whose strips are rendered ahead


class KeyframeCache:
    """Keyframe strips as small JPEGs under ``folder``, rendered a video at a time."""

    def __init__(self, folder: Path, catalogue: Catalogue) -> None:
        self.folder = folder
        self.catalogue = catalogue
        self._locks: dict[str, threading.Lock] = {}
        self._guard = threading.Lock()
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="keyframes")

    def path(self, segment: Segment, k: int) -> Path:
        key = hashlib.sha1(segment.id.encode()).hexdigest()[:16]
        return self.folder / key / f"{k:02d}.jpg"

    def _render_video(self, video: str) -> None:
        import cv2

        from envcomplex.io import atomic_write_bytes

        segments = [s for s in self.catalogue.segments if s.video == video]
        todo = [s for s in segments if not self.path(s, 11).exists()]
        if not todo:
            return
        reader = KeyframeReader(todo[0].video_path)
        for frames in reader.segments([(s.start_s, s.end_s) for s in todo]):
            segment = todo[frames.index]
            for k, image in enumerate(frames.frames or []):
                height = round(image.shape[0] * STRIP_WIDTH_PX / image.shape[1])
                small = cv2.resize(image, (STRIP_WIDTH_PX, height), interpolation=cv2.INTER_AREA)
                ok, jpeg = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 80])
                if ok:
                    atomic_write_bytes(self.path(segment, k), jpeg.tobytes())

    def render(self, segment: Segment) -> None:
        """Render the strips of ``segment``'s video unless cached (one pass per video)."""
        with self._guard:
            lock = self._locks.setdefault(segment.video, threading.Lock())
        with lock:
            self._render_video(segment.video)

    def prefetch(self, segments: list[Segment]) -> None:
        for segment in segments:
            self._pool.submit(self._quietly, segment)

    def _quietly(self, segment: Segment) -> None:
        with contextlib.suppress(VideoError):  # answered as a 404 when the page asks
            self.render(segment)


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


def create_app(
    catalogue: Catalogue,
    labels_dir: str | Path,
    settings: CampaignSettings,
    token: str | None = None,
    uncertainty: dict[str, float] | None = None,
):
    """The Flask app of one campaign (serve it with a threaded WSGI server)."""
    from flask import Flask, jsonify, request, send_file
    from werkzeug.exceptions import HTTPException

    labels_dir = Path(labels_dir)
    by_id = catalogue.by_id
    ids = [s.id for s in catalogue.segments]
    allowed_videos = {s.video_path.resolve() for s in catalogue.segments}
    keyframes = KeyframeCache(labels_dir / "cache" / "keyframes", catalogue)
    orders: dict[str, list[str]] = {}
    app = Flask(__name__, static_folder=str(STATIC_DIR), static_url_path="/static")
    app.config["MAX_CONTENT_LENGTH"] = 16 * 1024  # answers are tiny
    app.url_map.merge_slashes = False  # "/video//etc/x" reaches the check, not a redirect

    class BadRequest(Exception):
        def __init__(self, status: int, message: str) -> None:
            super().__init__(message)
            self.status = status

    @app.errorhandler(BadRequest)
    def _bad(e: BadRequest):
        return jsonify(error=str(e)), e.status

    @app.errorhandler(HTTPException)
    def _http(e: HTTPException):
        return jsonify(error=e.description), e.code

    def _token_ok() -> bool:
        given = (
            request.args.get("token")
            or request.headers.get("X-Labels-Token")
            or request.cookies.get("labels_token")
            or ""
        )
        return hmac.compare_digest(given.encode(), (token or "").encode())

    @app.before_request
    def _check_token():
        if token is not None and not _token_ok():
            raise BadRequest(403, "a valid token is required (open the URL serve printed)")

    @app.after_request
    def _remember_token(response):
        if token is not None and request.args.get("token"):
            response.set_cookie("labels_token", token, httponly=True, samesite="Strict")
        response.headers["X-Content-Type-Options"] = "nosniff"
        return response

    def _body() -> dict[str, Any]:
        body = request.get_json(silent=True)
        if not isinstance(body, dict):
            raise BadRequest(400, "the body must be a JSON object")
        return body

    def _log(body: dict[str, Any]) -> VolunteerLog:
        try:
            return VolunteerLog(logs_dir(labels_dir), check_volunteer(body.get("volunteer")))
        except ValueError as e:
            raise BadRequest(400, str(e)) from None

    def _order(volunteer: str) -> list[str]:
        if volunteer not in orders:
            orders[volunteer] = volunteer_order(
                ids, volunteer, settings.seed, settings.shared, uncertainty
            )
        return orders[volunteer]

    def _video_url(segment: Segment) -> str:
        return "/video/" + segment.video_path.relative_to(catalogue.root).as_posix()

    def _payload(segment: Segment) -> dict[str, Any]:
        return {
            "id": segment.id,
            "video": segment.video,
            "start_s": segment.start_s,
            "end_s": segment.end_s,
            "video_url": _video_url(segment),
            "trace": trace(segment),
        }

    def _progress(log: VolunteerLog, prefer: str | None = None) -> dict[str, Any]:
        state = log.state()
        order = _order(log.volunteer)
        todo = [s for s in order if s not in state.labels and s not in state.skipped]
        todo += [s for s in order if s in state.skipped]
        if prefer is not None and prefer not in state.labels:
            todo = [prefer] + [s for s in todo if s != prefer]
        counts = [0] * N_LEVELS
        for level, _ in state.labels.values():
            counts[level] += 1
        keyframes.prefetch([by_id[s] for s in todo[: _PREFETCH + 1]])
        return {
            "volunteer": log.volunteer,
            "total": len(order),
            "labelled": len(state.labels),
            "skipped": len(state.skipped),
            "counts": counts,
            "next": _payload(by_id[todo[0]]) if todo else None,
            "upcoming_segment": _payload(by_id[todo[1]]) if len(todo) > 1 else None,
        }

    @app.get("/")
    def index():
        return send_file(STATIC_DIR / "index.html", max_age=0)

    @app.get("/favicon.ico")
    def favicon():
        return "", 204

    @app.get("/api/levels")
    def levels():
        return jsonify(definitions=list(LEVEL_DEFINITIONS), segments=len(ids))

    @app.post("/api/session")
    def session():
        return jsonify(_progress(_log(_body())))

    @app.post("/api/answer")
    def answer():
        body = _body()
        log = _log(body)
        event, undone = body.get("event"), None
        if event in ("label", "skip") and body.get("segment") not in by_id:
            raise BadRequest(404, f"unknown segment {body.get('segment')!r}")
        if event == "undo":
            history = log.state().history
            if not history:
                raise BadRequest(409, "nothing to undo")
            undone = history[-1]["segment"]
        try:
            log.append(body)
        except ValueError as e:
            raise BadRequest(400, str(e)) from None
        return jsonify(_progress(log, prefer=undone))

    @app.get("/api/keyframe")
    def keyframe():
        segment = by_id.get(request.args.get("segment", ""))
        k = request.args.get("k", "")
        if segment is None:
            raise BadRequest(404, f"unknown segment {request.args.get('segment')!r}")
        if not (k.isdigit() and 0 <= int(k) < 12):
            raise BadRequest(400, f"k must be 0..11, got {k!r}")
        try:
            keyframes.render(segment)
        except VideoError as e:
            raise BadRequest(404, str(e)) from None
        path = keyframes.path(segment, int(k))
        if not path.exists():
            raise BadRequest(404, f"keyframe {k} of {segment.id} could not be decoded")
        return send_file(path, mimetype="image/jpeg", max_age=3600)

    @app.get("/video/<path:relative>")
    def video(relative: str):
        parts = relative.split("/")
        if relative.startswith("/") or "\\" in relative or any(p in ("", ".", "..") for p in parts):
            raise BadRequest(404, "no such video")
        path = (catalogue.root / relative).resolve()
        if not path.is_relative_to(catalogue.root) or path not in allowed_videos:
            raise BadRequest(404, "no such video")
        return send_file(path, mimetype="video/mp4", conditional=True, max_age=3600)

    return app


__all__ = ["STRIP_WIDTH_PX", "KeyframeCache", "create_app", "trace"]
