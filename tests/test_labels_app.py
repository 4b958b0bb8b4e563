"""Tests of the labelling app (envcomplex.labels.app) through its HTTP interface."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("flask")

from envcomplex.data.synthetic import write_video  # noqa: E402
from envcomplex.labels.app import ServeOptions, create_app, trace  # noqa: E402
from envcomplex.labels.campaign import CampaignSettings, save_campaign  # noqa: E402
from envcomplex.labels.cli import main  # noqa: E402
from envcomplex.labels.segments import Catalogue, volunteer_order  # noqa: E402

LEAD = "lead-token-0123456789"


@pytest.fixture(scope="module")
def videos(tmp_path_factory) -> Path:
    """A plain folder: two 8.5 s videos (2 segments each), and a symlink leading out."""
    base = tmp_path_factory.mktemp("videos")
    root = base / "root"
    write_video(root / "a.mp4", 8.5, 10.0, (64, 36), seed=1)
    write_video(root / "sub" / "b.mp4", 8.5, 10.0, (64, 36), seed=2)
    write_video(base / "outside.mp4", 4.5, 10.0, (64, 36), seed=3)
    (root / "link.mp4").symlink_to(base / "outside.mp4")
    return root


@pytest.fixture(scope="module")
def many(tmp_path_factory) -> Path:
    """Six 4.2 s videos of one segment each: every segment a new video."""
    root = tmp_path_factory.mktemp("many")
    for k in range(6):
        write_video(root / f"v{k}.mp4", 4.2, 10.0, (64, 36), seed=k)
    return root


def _app(root: Path, out: Path, token: str | None = None, shared: float = 0.5, **settings):
    catalogue = Catalogue.from_root(root)
    options = ServeOptions(token=token, lead_token=LEAD, min_watch_s=settings.pop("min_watch_s", 0),
                           practice=settings.pop("practice", {}))  # fmt: skip
    campaign = CampaignSettings(str(catalogue.root), 0, shared, **settings)
    save_campaign(out, campaign, catalogue)
    return create_app(catalogue, out, campaign, options).test_client()


def _answer(client, **body):
    return client.post("/api/answer", json={"volunteer": "ann", **body})


def _events(out: Path, name: str = "ann") -> list[dict]:
    path = out / "logs" / f"{name}.jsonl"
    return [json.loads(x) for x in path.read_text().splitlines()] if path.exists() else []


def test_catalogue_skips_the_symlink_out_of_the_root(videos) -> None:
    catalogue = Catalogue.from_root(videos)
    assert [s.id for s in catalogue.segments] == ["a@0", "a@4", "b@0", "b@4"]
    assert len(catalogue.skipped) == 1 and "link" in catalogue.skipped[0]
    assert "leads out of the root" in catalogue.skipped[0]


def test_label_undo_and_resume(videos, tmp_path) -> None:
    client = _app(videos, tmp_path)
    page = client.get("/")
    assert page.status_code == 200 and b"app.js" in page.data
    first = client.post("/api/session", json={"volunteer": "ann", "tab": "t1"}).get_json()
    order = volunteer_order(["a@0", "a@4", "b@0", "b@4"], "ann", 0, 0.5)
    assert first["total"] == 4 and first["next"]["id"] == order[0] and first["remaining"] == 4
    assert first["upcoming_segment"]["id"] == order[1] and first["new"]
    assert first["next"]["video_url"] in ("/video/a.mp4", "/video/sub/b.mp4")
    assert "level" not in first["next"] and "p0" not in json.dumps(first)  # no prediction
    after = _answer(
        client, tab="t1", event="label", segment=order[0], level=3, driving=1
    ).get_json()
    assert after["counts"] == [0, 0, 0, 1, 0] and after["next"]["id"] == order[1]
    after = _answer(client, tab="t1", event="skip", segment=order[1]).get_json()
    assert after["skipped"] == 1 and after["next"]["id"] == order[2]
    assert (
        after["labelled"] == 1 and after["remaining"] == 3 and after["total"] == 4
    )  # skips: not done
    after = _answer(
        client, tab="t1", event="label", segment=order[2], level=0, driving=0
    ).get_json()
    undone = _answer(client, tab="t1", event="undo").get_json()
    assert undone["next"]["id"] == order[2] and undone["labelled"] == 1
    # a new server over the same folder resumes: the unanswered one first, skipped last
    again = _app(videos, tmp_path).post("/api/session", json={"volunteer": "ann", "tab": "t1"})
    again = again.get_json()
    assert again["labelled"] == 1 and again["next"]["id"] == order[2] and not again["new"]
    assert again["upcoming_segment"]["id"] == order[3]


def test_two_tabs_of_one_volunteer_see_different_segments_and_undo_their_own(videos, tmp_path):
    client = _app(videos, tmp_path)
    one = client.post("/api/session", json={"volunteer": "ann", "tab": "one"}).get_json()
    two = client.post("/api/session", json={"volunteer": "ann", "tab": "two"}).get_json()
    assert one["next"]["id"] != two["next"]["id"]
    # a tab answering the segment the other tab shows is stale: refused, and told what is next
    stale = _answer(client, tab="two", event="label", segment=one["next"]["id"], level=4, driving=1)
    assert stale.status_code == 409 and "open in another of your tabs" in stale.get_json()["error"]
    assert stale.get_json()["progress"]["next"]["id"] == two["next"]["id"]
    _answer(client, tab="one", event="label", segment=one["next"]["id"], level=2, driving=1)
    # the same segment once more, from the other tab, is not a silent overwrite
    again = _answer(client, tab="two", event="label", segment=one["next"]["id"], level=4, driving=1)
    assert again.status_code == 409 and "labelled already" in again.get_json()["error"]
    _answer(client, tab="two", event="label", segment=two["next"]["id"], level=1, driving=1)
    assert _answer(client, tab="one", event="undo").status_code == 200  # one's own answer
    labels = {e["segment"]: e["level"] for e in _events(tmp_path) if e["event"] == "label"}
    assert labels == {one["next"]["id"]: 2, two["next"]["id"]: 1}
    events = _events(tmp_path)
    assert events[-1] == {"event": "undo", "tab": "one", "t": events[-1]["t"]}
    answers = client.get("/api/answers?volunteer=ANN").get_json()["answers"]
    assert [a["id"] for a in answers] == [two["next"]["id"]]  # one's label is undone
    nothing = _answer(client, tab="one", event="undo")  # one has nothing left to undo
    assert (
        nothing.status_code == 409 and "nothing to undo in this tab" in nothing.get_json()["error"]
    )
    changed = _answer(client, tab="one", event="label", segment=two["next"]["id"], level=3,
                      driving=1, change=True)  # fmt: skip
    assert changed.status_code == 200
    assert client.get("/api/answers?volunteer=ann").get_json()["answers"][0]["level"] == 3


def test_names_are_one_volunteer_whatever_their_case_and_spaces(videos, tmp_path) -> None:
    client = _app(videos, tmp_path)
    first = client.post("/api/session", json={"volunteer": " Dave", "tab": "t"}).get_json()
    assert first["volunteer"] == "dave"
    sid = first["next"]["id"]
    client.post("/api/answer", json={"volunteer": "DAVE ", "tab": "t", "event": "label",
                                     "segment": sid, "level": 1, "driving": 1})  # fmt: skip
    assert client.post("/api/session", json={"volunteer": "dave"}).get_json()["labelled"] == 1
    zed = client.post("/api/session", json={"volunteer": "zed\n"}).get_json()
    assert zed["volunteer"] == "zed"
    assert sorted(p.name for p in (tmp_path / "logs").iterdir()) == ["dave.jsonl"]


@pytest.mark.parametrize(
    ("body", "status", "message"),
    [
        ({"event": "label", "segment": "zzz@0", "level": 1, "driving": 1}, 404, "unknown segment"),
        ({"event": "label", "segment": [1], "level": 1, "driving": 1}, 404, "unknown segment"),
        ({"event": "label", "segment": {"a": 1}, "level": 1, "driving": 1}, 404, "unknown segment"),
        ({"event": "label", "segment": "a@0", "level": 7, "driving": 1}, 400, "level must be"),
        ({"event": "label", "segment": "a@0", "level": 1.5, "driving": 1}, 400, "level must be"),
        ({"event": "label", "segment": "a@0", "level": 1}, 400, "driving must be"),
        ({"event": "erase", "segment": "a@0"}, 400, "event must be"),
        ({"event": "undo"}, 409, "nothing to undo"),
        ({"event": "skip", "segment": "a@0", "volunteer": "../etc"}, 400, "volunteer name"),
        ({"event": "skip", "segment": "a@0", "volunteer": ["ann"]}, 400, "volunteer name"),
        ({"event": "skip", "segment": "a@0", "tab": "../x"}, 400, "tab must be"),
    ],
)
def test_bad_answers_are_4xx_and_leave_the_log_alone(videos, tmp_path, body, status, message):
    client = _app(videos, tmp_path)
    response = _answer(client, **body)
    assert response.status_code == status and message in response.get_json()["error"]
    assert not (tmp_path / "logs").exists() or not any((tmp_path / "logs").iterdir())


@pytest.mark.parametrize(
    "data",
    [
        b"not json",
        b"[1, 2]",
        b'"text"',
        b"{" * 20000,
        b"[" * 5000 + b"]" * 5000,
        b'{"a":' * 5000 + b"1" + b"}" * 5000,
    ],  # fmt: skip
)
def test_malformed_bodies_are_400(videos, tmp_path, data) -> None:
    client = _app(videos, tmp_path)
    response = client.post("/api/answer", data=data, content_type="application/json")
    assert response.status_code in (400, 413) and "error" in response.get_json()


@pytest.mark.parametrize(
    "path",
    [
        "/video/../outside.mp4",
        "/video/sub/../../outside.mp4",
        "/video/%2e%2e/outside.mp4",
        "/video//etc/passwd",
        "/video/%2Fetc%2Fpasswd",
        "/video/link.mp4",  # a symlink in the root, to a file outside it
        "/video/sub",
        "/video/nothing.mp4",
        "/video/a.mp4%00",
        "/video/a.mp4%00.png",
        "/api/strip?segment=%C2%B2",
        "/api/strip?segment=a@0%00",
        "/api/trace?segment=%E2%80%AE",
    ],
)
def test_only_catalogue_videos_under_the_root_are_served(videos, tmp_path, path) -> None:
    response = _app(videos, tmp_path).get(path)
    assert response.status_code in (403, 404), response.status_code
    assert not response.data.startswith(b"\x00\x00\x00")  # no mp4 bytes
    assert "error" in response.get_json()


def test_videos_are_served_with_range_requests(videos, tmp_path) -> None:
    client = _app(videos, tmp_path)
    full = client.get("/video/sub/b.mp4")
    assert full.status_code == 200 and full.data == (videos / "sub" / "b.mp4").read_bytes()
    part = client.get("/video/sub/b.mp4", headers={"Range": "bytes=10-19"})
    assert part.status_code == 206 and part.data == full.data[10:20]
    assert part.headers["Content-Range"].startswith("bytes 10-19/")


def test_a_strip_is_one_small_jpeg_rendered_in_the_background(videos, tmp_path) -> None:
    import cv2
    import numpy as np

    client = _app(videos, tmp_path)
    response = client.get("/api/strip?segment=a@4")
    assert response.status_code in (200, 202)
    for _ in range(100):  # the page asks again until it is there
        if response.status_code == 200:
            break
        assert response.get_json()["pending"] and response.get_json()["retry_ms"] > 0
        time.sleep(0.05)
        response = client.get("/api/strip?segment=a@4")
    assert response.status_code == 200 and response.mimetype == "image/jpeg"
    image = cv2.imdecode(np.frombuffer(response.data, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (180, 960, 3)  # 12 keyframes of 160 x 90, 6 in a row
    assert len(list((tmp_path / "cache" / "strips").glob("*.jpg"))) >= 1
    assert client.get("/api/strip?segment=a@9").status_code == 404


def test_session_renders_the_next_strips_ahead(many, tmp_path) -> None:
    client = _app(many, tmp_path, shared=0.0)
    client.post("/api/session", json={"volunteer": "ann", "tab": "t"})
    strips = client.application.config["campaign"]["strips"]
    folder = tmp_path / "cache" / "strips"
    for _ in range(400):  # nobody asked for a strip: the next 4 are made anyway
        if strips.pending() == 0 and len(list(folder.glob("*.jpg"))) == 4:
            break
        time.sleep(0.05)
    assert len(list(folder.glob("*.jpg"))) == 4 and strips.pending() == 0


def test_a_label_before_the_minimum_watching_time_is_refused(videos, tmp_path) -> None:
    client = _app(videos, tmp_path, min_watch_s=1.5)
    first = client.post("/api/session", json={"volunteer": "ann", "tab": "t"}).get_json()
    sid = first["next"]["id"]
    early = _answer(client, tab="t", event="label", segment=sid, level=1, driving=1)
    assert early.status_code == 409 and "watch the segment for 1.5 s" in early.get_json()["error"]
    assert _events(tmp_path) == []
    assert _answer(client, tab="t", event="skip", segment=sid).status_code == 200  # a skip may
    time.sleep(1.1)  # 1.5 s less the slack for the request's way there
    sid = client.post("/api/session", json={"volunteer": "ann", "tab": "t"}).get_json()["next"][
        "id"
    ]
    time.sleep(1.1)
    assert (
        _answer(client, tab="t", event="label", segment=sid, level=1, driving=1).status_code == 200
    )


def test_each_segment_goes_to_k_volunteers(many, tmp_path) -> None:
    client = _app(many, tmp_path, shared=0.0, per_segment=2)
    done: dict[str, list[str]] = {}
    for name in ("ann", "bob", "cid"):
        p = client.post("/api/session", json={"volunteer": name, "tab": name}).get_json()
        while p["next"] is not None:
            sid = p["next"]["id"]
            done.setdefault(sid, []).append(name)
            body = {"volunteer": name, "tab": name, "event": "label", "segment": sid, "level": 1,
                    "driving": 1}  # fmt: skip
            p = client.post("/api/answer", json=body).get_json()
    assert sorted(done) == [f"v{k}@0" for k in range(6)]
    assert all(len(names) == 2 for names in done.values())  # K each, nobody a third time
    counts = {n: sum(n in names for names in done.values()) for n in ("ann", "bob", "cid")}
    assert counts["ann"] == 6 and counts["bob"] == 6 and counts["cid"] == 0


def test_gold_is_mixed_in_unmarked_and_checked_by_agree(many, tmp_path, capsys) -> None:
    gold_csv = tmp_path / "gold.csv"
    gold_csv.write_text("video,start_s,end_s,complexity,driving\nv0,0,4,3,1\nv1,0,4,0,1\n")
    out = tmp_path / "labels"
    argv = ["serve", "--videos", str(many), "--out", str(out), "--gold", str(gold_csv),
            "--gold-rate", "0.34", "--shared", "0", "--min-watch-s", "0"]  # fmt: skip
    from envcomplex.labels import cli

    started = {}

    def fake_server(app, host, port):  # serve the app in the test's client instead
        started["client"] = app.test_client()
        return None, 0, lambda: None, lambda: None, "test"

    cli._server, real = fake_server, cli._server
    try:
        assert main(argv) == 0
    finally:
        cli._server = real
    assert (out / "gold.csv").read_text() == gold_csv.read_text()
    client = started["client"]
    seen = {}
    for name, level in (("ann", 3), ("bob", 1)):
        p = client.post("/api/session", json={"volunteer": name, "tab": name}).get_json()
        order = []
        while p["next"] is not None:
            assert set(p["next"]) == {"id", "video", "start_s", "end_s", "video_url", "has_trace"}
            order.append(p["next"]["id"])
            body = {"volunteer": name, "tab": name, "event": "label", "segment": p["next"]["id"],
                    "level": level if p["next"]["id"] in ("v0@0", "v1@0") else 2, "driving": 1}  # fmt: skip
            p = client.post("/api/answer", json=body).get_json()
        seen[name] = order
        gold_at = [k for k, s in enumerate(order) if s in ("v0@0", "v1@0")]
        assert len(order) == 6 and gold_at[0] == 2  # one gold after every 2 others
    assert main(["agree", str(out), "--bootstrap", "20"]) == 0
    report = json.loads((out / "agreement.json").read_text())
    gold = {g["volunteer"]: g for g in report["gold"]}
    assert gold["ann"]["segments"] == 2 and gold["ann"]["exact"] == 0.5
    assert gold["bob"]["exact"] == 0.0 and gold["bob"]["flagged"]
    assert main(["merge", str(out)]) == 0
    merged = (out / "merged.csv").read_text().splitlines()
    assert "v0,0,4,3,1" in merged and "v1,0,4,0,1" in merged  # the lead's gold levels


def test_practice_answers_are_kept_apart_and_never_merged(videos, tmp_path) -> None:
    client = _app(videos, tmp_path, practice={"a@0": (2, 1)})
    first = client.post("/api/practice", json={"volunteer": "ann", "tab": "t"}).get_json()
    assert first["total"] == 1 and first["done"] == 0 and first["next"]["id"] == "a@0"
    reply = client.post("/api/practice", json={"volunteer": "ann", "tab": "t", "segment": "a@0",
                                               "level": 4, "driving": 1}).get_json()  # fmt: skip
    assert (reply["given"], reply["known"]) == (4, 2) and reply["next"] is None
    session = client.post("/api/session", json={"volunteer": "ann", "tab": "t"}).get_json()
    assert session["practice"] == {"total": 1, "done": 1} and session["total"] == 3  # a@0 is out
    refused = _answer(client, tab="t", event="label", segment="a@0", level=1, driving=1)
    assert refused.status_code == 400 and "practice segment" in refused.get_json()["error"]
    assert (tmp_path / "practice" / "ann.jsonl").is_file() and _events(tmp_path) == []
    assert main(["merge", str(tmp_path)]) == 0
    assert "a,0,4,," in (tmp_path / "merged.csv").read_text()  # the practice answer is not there


def test_the_lead_reviews_disputes_and_the_final_level_wins(videos, tmp_path) -> None:
    client = _app(videos, tmp_path, shared=1.0)
    for name, level in (("ann", 0), ("bob", 3)):
        body = {"volunteer": name, "event": "label", "segment": "a@0", "level": level, "driving": 1}
        assert client.post("/api/answer", json=body).status_code == 200
    assert client.get("/api/review").status_code == 403  # the lead's token is needed
    assert client.get("/status").status_code == 403
    rows = client.get(f"/api/review?lead={LEAD}").get_json()
    assert [r["id"] for r in rows["segments"]] == ["a@0"] and rows["segments"][0]["final"] is None
    assert rows["segments"][0]["levels"] == {"ann": 0, "bob": 3}
    assert client.post("/api/review", json={"segment": "a@0", "level": 2}).status_code == 200
    assert client.get("/api/review").get_json()["reviewed"] == 1  # the cookie carries the token
    assert client.get("/review").status_code == 200 and client.get("/status").status_code == 200

    def strict(constant):  # what a browser's JSON.parse refuses
        raise AssertionError(f"{constant} in /api/status")

    status = json.loads(client.get("/api/status").data, parse_constant=strict)
    assert {v["volunteer"] for v in status["volunteers"]} == {"ann", "bob"}
    assert status["to_review"] == 1 and status["reviewed"] == 1 and status["segments"] == 4
    assert main(["merge", str(tmp_path)]) == 0
    assert "a,0,4,2,1" in (tmp_path / "merged.csv").read_text().splitlines()
    assert (tmp_path / "merged_review.csv").read_text().splitlines()[1] == "a@0,3,2,0,3"


def test_a_token_is_required_when_set(videos, tmp_path) -> None:
    token = "s3cret-token-123"
    client = _app(videos, tmp_path, token=token)
    assert client.get("/").status_code == 403
    assert client.get("/api/levels?token=wrong-token-0000").status_code == 403
    assert client.get(f"/?token={token}").status_code == 200  # and sets the cookie
    assert client.get("/api/levels").status_code == 200
    other = _app(videos, tmp_path, token=token)
    assert other.get("/api/levels", headers={"X-Labels-Token": token}).status_code == 200
    assert other.get("/api/status", headers={"X-Labels-Token": token}).status_code == 403


def test_two_volunteers_in_two_tabs_each_lose_no_answer(videos, tmp_path) -> None:
    from werkzeug.serving import make_server

    catalogue = Catalogue.from_root(videos)
    settings = CampaignSettings(str(catalogue.root), 0, 0.5)
    save_campaign(tmp_path, settings, catalogue)
    app = create_app(catalogue, tmp_path, settings, ServeOptions(min_watch_s=0))
    server = make_server("127.0.0.1", 0, app, threaded=True)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{server.server_port}/api/answer"
    ids, per_tab, errors = [s.id for s in catalogue.segments], 25, []

    def tab(volunteer: str, t: int) -> None:
        for i in range(per_tab):
            body = {"volunteer": volunteer, "event": "label", "segment": ids[i % 4],
                    "level": (t + i) % 5, "driving": 1, "change": True}  # fmt: skip
            request = urllib.request.Request(
                url, json.dumps(body).encode(), {"Content-Type": "application/json"}
            )
            try:
                with urllib.request.urlopen(request, timeout=30) as response:
                    assert response.status == 200
            except Exception as e:  # noqa: BLE001 - reported below
                errors.append(repr(e))

    try:
        threads = [
            threading.Thread(target=tab, args=(v, t)) for v in ("ann", "bob") for t in (0, 1)
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        server.shutdown()
        server.server_close()
    assert errors == []
    for volunteer in ("ann", "bob"):
        events = _events(tmp_path, volunteer)
        assert len(events) == 2 * per_tab
        assert sorted(e["level"] for e in events) == sorted(
            (t + i) % 5 for t in (0, 1) for i in range(per_tab)
        )


def test_trace_from_a_real_info_file(tmp_path, bdd_info_dir) -> None:
    info = next(p for p in sorted(bdd_info_dir.glob("*.json")))
    root = tmp_path / "bdd"
    write_video(root / "videos" / "train" / f"{info.stem}.mov", 8.2, 5.0, (64, 36))
    (root / "info" / "train").mkdir(parents=True)
    shutil.copy(info, root / "info" / "train" / info.name)
    segment = Catalogue.from_root(root).segments[1]
    values = trace(segment)
    assert values is not None and len(values["speed"]) == 40
    assert all(0 <= v < 60 for v in values["speed"])


def test_a_dynamics_csv_beside_a_video_gives_its_trace(tmp_path) -> None:
    root = tmp_path / "mine"
    write_video(root / "drive.mp4", 4.2, 10.0, (64, 36))
    rows = [f"{t / 10:.1f},36,0,0,0" for t in range(45)]
    (root / "drive.dynamics.csv").write_text("t_s,speed_kmh,a_x_mps2,a_y_mps2,yaw_rate_radps\n"
                                             + "\n".join(rows) + "\n")  # fmt: skip
    client = _app(root, tmp_path / "labels")
    values = client.get("/api/trace?segment=drive@0").get_json()["trace"]
    assert values["speed"] == [10.0] * 40


def _serve(argv: list[str]) -> tuple[subprocess.Popen, list[str]]:
    command = [sys.executable, "-m", "envcomplex.labels", "serve", *argv]
    server = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = []
    while not any(line.startswith("answers go to") for line in lines):
        line = server.stdout.readline()
        if not line:
            raise AssertionError(f"serve ended: {server.stderr.read()}")
        lines.append(line.strip())
    return server, lines


def test_serve_starts_on_localhost_and_refuses_short_tokens(videos, tmp_path) -> None:
    argv = ["--videos", str(videos), "--out", str(tmp_path / "labels"), "--port", "0"]
    server, lines = _serve(argv)
    try:
        assert lines[0].startswith("skipped link: ")  # the symlink out of the root
        assert "4 segments of 2 videos; open http://127.0.0.1:" in lines[1]
        assert lines[2] == "campaign: 3 volunteers a segment, shared 0.2"
        assert "the lead's pages: http://127.0.0.1:" in lines[3] and "(werkzeug server)" in lines[3]
        base = lines[1].split("open ")[1].strip()
        with urllib.request.urlopen(base + "api/levels", timeout=10) as response:
            data = json.loads(response.read())
        assert data["segments"] == 4 and data["min_watch_s"] == 4.0 and "D" in str(data["keys"])
        lead = lines[3].split("pages: ")[1].split(" and ")[0]
        with urllib.request.urlopen(lead.replace("/status?", "/api/status?"), timeout=30) as r:
            assert json.loads(r.read())["segments"] == 4
    finally:
        server.terminate()
        server.wait(timeout=10)
    short = [*argv, "--host", "0.0.0.0", "--allow-remote", "--token", "abc"]
    run = subprocess.run([sys.executable, "-m", "envcomplex.labels", "serve", *short],
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert run.returncode == 2
    assert run.stderr.strip() == "error: --token must be at least 12 characters"


def test_beyond_loopback_a_production_server_and_the_token(videos, tmp_path) -> None:
    token = "remote-token-0123"
    argv = ["--videos", str(videos), "--out", str(tmp_path / "labels"), "--port", "0",
            "--host", "0.0.0.0", "--allow-remote", "--token", token]  # fmt: skip
    server, lines = _serve(argv)
    try:
        assert "(waitress server)" in lines[3]
        base = lines[1].split("open ")[1].split("?")[0].replace("0.0.0.0", "127.0.0.1")
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(base + "api/levels", timeout=10)
        assert refused.value.code == 403
        request = urllib.request.Request(base + "api/levels", headers={"X-Labels-Token": token})
        with urllib.request.urlopen(request, timeout=10) as response:
            assert response.status == 200 and response.headers["Server"] == "waitress"
        with urllib.request.urlopen(base + "video/a.mp4?token=" + token, timeout=10) as response:
            assert response.read() == (videos / "a.mp4").read_bytes()
    finally:
        server.terminate()
        server.wait(timeout=10)


def test_commands_end_to_end(videos, tmp_path, capsys) -> None:
    out = tmp_path / "labels"
    assert main(["serve", "--videos", str(videos), "--out", str(out), "--host", "0.0.0.0"]) == 2
    assert "add --allow-remote" in capsys.readouterr().err
    client = _app(videos, out)
    for volunteer, levels in (("ann", (0, 1, 2, 4)), ("bob", (0, 2, 2, 1))):
        for sid, level in zip(("a@0", "a@4", "b@0", "b@4"), levels):
            body = {"volunteer": volunteer, "event": "label", "segment": sid, "level": level,
                    "driving": 1}  # fmt: skip
            assert client.post("/api/answer", json=body).status_code == 200
    assert main(["export", str(out)]) == 0
    assert "ann: 4 of 4 segments labelled" in capsys.readouterr().out
    assert (out / "export" / "bob.csv").read_text().splitlines()[1] == "a,0,4,0,1"
    assert main(["check", "--labels", str(out / "export" / "ann.csv")]) == 0
    assert main(["agree", str(out), "--bootstrap", "50"]) == 0
    report = json.loads((out / "agreement.json").read_text())
    assert report["pairs"][0]["segments"] == 4 and (out / "agreement_confusion.png").is_file()
    assert main(["merge", str(out)]) == 0
    assert "1 with levels 2 or more apart" in capsys.readouterr().out
    assert (out / "merged_review.csv").read_text().splitlines()[1] == "b@4,3,,4,1"
    assert main(["export", str(out), "--volunteer", "zed"]) == 2
    assert main(["agree", str(tmp_path / "none")]) == 2
    assert "no campaign here" in capsys.readouterr().err
    with pytest.raises(ValueError, match="was made with other settings: shared 0.5 \\(now 0.1\\)"):
        _app(videos, out, shared=0.1)
