"""Tests of the labelling app (envcomplex.labels.app) through its HTTP interface."""

from __future__ import annotations

import json
import shutil
import threading
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("flask")

from envcomplex.data.synthetic import write_video  # noqa: E402
from envcomplex.labels.app import create_app, trace  # noqa: E402
from envcomplex.labels.campaign import CampaignSettings, save_campaign  # noqa: E402
from envcomplex.labels.cli import main  # noqa: E402
from envcomplex.labels.segments import Catalogue, volunteer_order  # noqa: E402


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


def _app(root: Path, out: Path, token: str | None = None, shared: float = 0.5):
    catalogue = Catalogue.from_root(root)
    settings = CampaignSettings(str(catalogue.root), 0, shared)
    save_campaign(out, settings, catalogue)
    return create_app(catalogue, out, settings, token).test_client()


def _answer(client, **body):
    return client.post("/api/answer", json={"volunteer": "ann", **body})


def test_catalogue_skips_the_symlink_out_of_the_root(videos) -> None:
    catalogue = Catalogue.from_root(videos)
    assert [s.id for s in catalogue.segments] == ["a@0", "a@4", "b@0", "b@4"]
    assert len(catalogue.skipped) == 1 and "link" in catalogue.skipped[0]
    assert "leads out of the root" in catalogue.skipped[0]


def test_label_undo_and_resume(videos, tmp_path) -> None:
    client = _app(videos, tmp_path)
    page = client.get("/")
    assert page.status_code == 200 and b"app.js" in page.data
    first = client.post("/api/session", json={"volunteer": "ann"}).get_json()
    order = volunteer_order(["a@0", "a@4", "b@0", "b@4"], "ann", 0, 0.5)
    assert first["total"] == 4 and first["next"]["id"] == order[0]
    assert first["upcoming_segment"]["id"] == order[1]
    assert first["next"]["video_url"] in ("/video/a.mp4", "/video/sub/b.mp4")
    assert "level" not in first["next"] and "p0" not in json.dumps(first)  # no prediction
    after = _answer(client, event="label", segment=order[0], level=3, driving=1).get_json()
    assert after["counts"] == [0, 0, 0, 1, 0] and after["next"]["id"] == order[1]
    after = _answer(client, event="skip", segment=order[1]).get_json()
    assert after["skipped"] == 1 and after["next"]["id"] == order[2]
    after = _answer(client, event="label", segment=order[2], level=0, driving=0).get_json()
    undone = _answer(client, event="undo").get_json()
    assert undone["next"]["id"] == order[2] and undone["labelled"] == 1
    # a new server over the same folder resumes: the unanswered one first, skipped last
    again = _app(videos, tmp_path).post("/api/session", json={"volunteer": "ann"}).get_json()
    assert again["labelled"] == 1 and again["next"]["id"] == order[2]
    assert again["upcoming_segment"]["id"] == order[3]


@pytest.mark.parametrize(
    ("body", "status", "message"),
    [
        ({"event": "label", "segment": "zzz@0", "level": 1, "driving": 1}, 404, "unknown segment"),
        ({"event": "label", "segment": "a@0", "level": 7, "driving": 1}, 400, "level must be"),
        ({"event": "label", "segment": "a@0", "level": 1.5, "driving": 1}, 400, "level must be"),
        ({"event": "label", "segment": "a@0", "level": 1}, 400, "driving must be"),
        ({"event": "erase", "segment": "a@0"}, 400, "event must be"),
        ({"event": "undo"}, 409, "nothing to undo"),
        ({"event": "skip", "segment": "a@0", "volunteer": "../etc"}, 400, "volunteer name"),
    ],
)
def test_bad_answers_are_4xx_and_leave_the_log_alone(videos, tmp_path, body, status, message):
    client = _app(videos, tmp_path)
    response = _answer(client, **body)
    assert response.status_code == status and message in response.get_json()["error"]
    assert not (tmp_path / "logs").exists() or not any((tmp_path / "logs").iterdir())


@pytest.mark.parametrize("data", [b"not json", b"[1, 2]", b'"text"', b"{" * 20000])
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
    ],
)
def test_only_catalogue_videos_under_the_root_are_served(videos, tmp_path, path) -> None:
    response = _app(videos, tmp_path).get(path)
    assert response.status_code in (403, 404), response.status_code
    assert not response.data.startswith(b"\x00\x00\x00")  # no mp4 bytes


def test_videos_are_served_with_range_requests(videos, tmp_path) -> None:
    client = _app(videos, tmp_path)
    full = client.get("/video/sub/b.mp4")
    assert full.status_code == 200 and full.data == (videos / "sub" / "b.mp4").read_bytes()
    part = client.get("/video/sub/b.mp4", headers={"Range": "bytes=10-19"})
    assert part.status_code == 206 and part.data == full.data[10:20]
    assert part.headers["Content-Range"].startswith("bytes 10-19/")


def test_keyframes_are_small_jpegs_rendered_once(videos, tmp_path) -> None:
    import cv2
    import numpy as np

    client = _app(videos, tmp_path)
    response = client.get("/api/keyframe?segment=a@4&k=11")
    assert response.status_code == 200 and response.mimetype == "image/jpeg"
    image = cv2.imdecode(np.frombuffer(response.data, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (90, 160, 3)
    assert len(list((tmp_path / "cache" / "keyframes").rglob("*.jpg"))) == 24  # both of a's
    assert client.get("/api/keyframe?segment=a@4&k=12").status_code == 400
    assert client.get("/api/keyframe?segment=a@9&k=1").status_code == 404


def test_a_token_is_required_when_set(videos, tmp_path) -> None:
    token = "s3cret-token-123"
    client = _app(videos, tmp_path, token=token)
    assert client.get("/").status_code == 403
    assert client.get("/api/levels?token=wrong-token-0000").status_code == 403
    assert client.get(f"/?token={token}").status_code == 200  # and sets the cookie
    assert client.get("/api/levels").status_code == 200
    other = _app(videos, tmp_path, token=token)
    assert other.get("/api/levels", headers={"X-Labels-Token": token}).status_code == 200


def test_two_volunteers_in_two_tabs_each_lose_no_answer(videos, tmp_path) -> None:
    from werkzeug.serving import make_server

    catalogue = Catalogue.from_root(videos)
    settings = CampaignSettings(str(catalogue.root), 0, 0.5)
    save_campaign(tmp_path, settings, catalogue)
    server = make_server("127.0.0.1", 0, create_app(catalogue, tmp_path, settings), threaded=True)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{server.server_port}/api/answer"
    ids, per_tab, errors = [s.id for s in catalogue.segments], 25, []

    def tab(volunteer: str, t: int) -> None:
        for i in range(per_tab):
            body = {"volunteer": volunteer, "event": "label", "segment": ids[i % 4],
                    "level": (t + i) % 5, "driving": 1}  # fmt: skip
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
        lines = (tmp_path / "logs" / f"{volunteer}.jsonl").read_text().splitlines()
        events = [json.loads(line) for line in lines]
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


def test_serve_starts_on_localhost_and_refuses_short_tokens(videos, tmp_path) -> None:
    import subprocess
    import sys

    command = [sys.executable, "-m", "envcomplex.labels", "serve", "--videos", str(videos),
               "--out", str(tmp_path / "labels"), "--port", "0"]  # fmt: skip
    server = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = server.stdout.readline()
        assert line.startswith("skipped link: ")  # the symlink out of the root
        line = server.stdout.readline()
        assert "4 segments of 2 videos; open http://127.0.0.1:" in line
        base = line.split("open ")[1].strip()
        with urllib.request.urlopen(base + "api/levels", timeout=10) as response:
            assert json.loads(response.read())["segments"] == 4
    finally:
        server.terminate()
        server.wait(timeout=10)
    short = [*command[:-2], "--host", "0.0.0.0", "--allow-remote", "--token", "abc"]
    run = subprocess.run(short, capture_output=True, text=True, timeout=60)
    assert (
        run.returncode == 2
        and run.stderr.strip() == "error: --token must be at least 12 characters"
    )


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
    assert (out / "merged_review.csv").read_text().splitlines()[1] == "b@4,3,4,1"
    assert main(["export", str(out), "--volunteer", "zed"]) == 2
    assert main(["agree", str(tmp_path / "none")]) == 2
    assert "no campaign here" in capsys.readouterr().err
    with pytest.raises(ValueError, match="was made with"):
        _app(videos, out, shared=0.1)
