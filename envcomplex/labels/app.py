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

Here: :func:`create_app`. The routes, by concern, are in :mod:`envcomplex.labels.routes`;
what they share (:class:`ServeOptions`, the campaign's state, :class:`BadRequest`,
:func:`trace`) in :mod:`envcomplex.labels.state`.
"""

from __future__ import annotations

from pathlib import Path

from envcomplex.labels.campaign import CampaignSettings
from envcomplex.labels.segments import Catalogue
from envcomplex.labels.state import (
    AHEAD,
    STATIC_DIR,
    BadRequest,
    CampaignState,
    ServeOptions,
    trace,
)
from envcomplex.labels.strips import StripCache


def create_app(
    catalogue: Catalogue,
    labels_dir: str | Path,
    settings: CampaignSettings,
    options: ServeOptions | None = None,
    strips: StripCache | None = None,
):
    """The Flask app of one campaign (serve it with a threaded WSGI server)."""
    from flask import Flask

    from envcomplex.labels.routes import register_routes

    labels_dir = Path(labels_dir)
    campaign = CampaignState.open(
        catalogue, labels_dir, settings, options or ServeOptions(), strips
    )
    app = Flask(__name__, static_folder=str(STATIC_DIR), static_url_path="/static")
    app.config["MAX_CONTENT_LENGTH"] = 16 * 1024  # answers are tiny
    app.url_map.merge_slashes = False  # "/video//etc/x" reaches the check, not a redirect
    app.config["campaign"] = {"assigner": campaign.assigner, "strips": campaign.strips}
    register_routes(app, campaign)
    return app


__all__ = ["AHEAD", "BadRequest", "ServeOptions", "create_app", "trace"]
