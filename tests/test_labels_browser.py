"""The labelling page in a real browser (the system's headless Chromium, via Selenium), as
volunteers use it: held keys, Space after a click, two tabs, cold strips, instructions and
practice, the done screen, reloads, the video controls, a 1024x700 screen."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

pytest.importorskip("flask")

from envcomplex.data.labels import read_labels  # noqa: E402
from envcomplex.labels.app import ServeOptions, create_app  # noqa: E402
from envcomplex.labels.browser import chromium_driver, missing_browser, serve_in_thread  # noqa: E402
from envcomplex.labels.campaign import CampaignSettings, save_campaign  # noqa: E402
from envcomplex.labels.cli import main  # noqa: E402
from envcomplex.labels.segments import Catalogue  # noqa: E402
from envcomplex.labels.strips import StripCache  # noqa: E402

pytestmark = pytest.mark.skipif(
    missing_browser() is not None, reason=f"browser test: {missing_browser()}"
)
SHOWN = "[va, vb, vc].find((v) => !v.hidden)"


@pytest.fixture(scope="module")
def driver():
    d = chromium_driver()
    yield d
    d.quit()


@pytest.fixture(scope="module")
def many(tmp_path_factory, ffmpeg: str, real_dashcam_dir: Path) -> Path:
    """Eight 4.4 s H.264 videos of one segment each, cut from the real clips (a browser plays
    H.264, not OpenCV's MPEG-4): every segment a new video."""
    import subprocess

    root = tmp_path_factory.mktemp("many")
    clips = sorted(real_dashcam_dir.glob("*.mp4"))
    for k in range(8):
        subprocess.run([ffmpeg, "-hide_banner", "-loglevel", "error", "-y", "-ss", f"{k % 4}",
                        "-i", str(clips[k % 2]), "-t", "4.4", "-an", "-vf", "scale=480:270",
                        "-c:v", "libx264", "-preset", "ultrafast", str(root / f"clip{k}.mp4")],
                       check=True)  # fmt: skip
    return root


def _serve(root: Path, out: Path, strips=None, shared: float = 0.5, **options):
    catalogue = Catalogue.from_root(root)
    settings = CampaignSettings(str(catalogue.root), 0, shared, per_segment=options.pop("k", 0))
    save_campaign(out, settings, catalogue)
    options.setdefault("min_watch_s", 0.0)
    return serve_in_thread(create_app(catalogue, out, settings, ServeOptions(**options), strips))


def _events(out: Path, name: str = "ann", folder: str = "logs") -> list[dict]:
    path = out / folder / f"{name}.jsonl"
    return [json.loads(x) for x in path.read_text().splitlines()] if path.exists() else []


class Page:
    """One tab of the labelling page."""

    def __init__(self, driver, url: str) -> None:
        from selenium.webdriver.support.ui import WebDriverWait

        self.d, self.url = driver, url
        self.wait = WebDriverWait(driver, 20)
        driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                               {"width": 1024, "height": 700, "deviceScaleFactor": 1, "mobile": False})  # fmt: skip
        driver.get(url)
        driver.execute_script("localStorage.clear()")

    def js(self, script: str):
        return self.d.execute_script(script)

    def sign_in(self, name: str, start: bool = True) -> None:
        from selenium.webdriver.common.by import By

        box = self.d.find_element(By.ID, "name")
        box.clear()
        box.send_keys(name + "\n")
        self.wait.until(
            lambda d: self.js("return $('start').hidden"),
            message=self.js("return $('start-error').textContent"),
        )
        if start and not self.js("return $('instructions').hidden"):
            self.js("$('start-labelling').click()")
        if start:
            self.wait_playing()

    def status(self) -> str:
        return self.js("return $('status').textContent")

    def shown(self) -> dict:
        return self.js(f"const v = {SHOWN}; return {{id: v.segment && v.segment.id, t: v.currentTime,"
                       " paused: v.paused, rate: v.playbackRate, current: state.current && state.current.id}")  # fmt: skip

    def wait_playing(self) -> None:
        self.wait.until(lambda d: self.js(f"const v = {SHOWN}; return !!v && v.readyState >= 2 && "
                                          "state.firstFrameAt !== null"), message="no frame shown")  # fmt: skip

    def key(self, key: str) -> None:
        """A real press: keydown and keyup as the browser's input layer sends them."""
        code = {" ": "Space", ",": "Comma", ".": "Period"}.get(
            key, f"Key{key.upper()}" if key.isalpha() else f"Digit{key}"
        )
        for kind in ("keyDown", "keyUp"):
            self.d.execute_cdp_cmd("Input.dispatchKeyEvent", {"type": kind, "key": key, "code": code,
                                   "text": key if kind == "keyDown" else "", "windowsVirtualKeyCode": ord(key.upper())})  # fmt: skip

    def hold(self, key: str, repeats: int) -> None:
        """One key held down: a press, ``repeats`` auto-repeats, a release."""
        base = {"key": key, "code": f"Digit{key}", "windowsVirtualKeyCode": ord(key)}
        self.d.execute_cdp_cmd("Input.dispatchKeyEvent", {"type": "keyDown", "text": key, **base})
        for _ in range(repeats):
            time.sleep(0.03)
            self.d.execute_cdp_cmd("Input.dispatchKeyEvent",
                                   {"type": "keyDown", "text": key, "autoRepeat": True, **base})  # fmt: skip
        self.d.execute_cdp_cmd("Input.dispatchKeyEvent", {"type": "keyUp", **base})


def test_label_by_keys_undo_reload_resume_and_export(driver, real_dashcam_dir, tmp_path) -> None:
    with _serve(real_dashcam_dir, tmp_path, min_watch_s=0.5) as url:
        page = Page(driver, url)
        page.sign_in("Ann ")  # one name, whatever its case and spaces
        assert page.status().startswith("0 labelled, 4 to go")
        video = page.shown()
        assert not video["paused"] and video["id"] == video["current"]
        page.wait.until(lambda d: page.js("return $('strip').naturalWidth") == 960)
        time.sleep(0.6)
        page.key("2")
        page.wait.until(lambda d: page.status().startswith("1 labelled"))
        page.key("d")  # not driving, for the next label
        page.wait_playing()
        time.sleep(0.6)
        page.key("0")
        page.wait.until(lambda d: page.status().startswith("2 labelled"))
        page.key("u")  # undoes the 0
        page.wait.until(lambda d: page.status().startswith("1 labelled"))
        driver.refresh()  # the name is remembered, the tab too; the log says where to go on
        page.wait.until(lambda d: d.find_element("id", "name").get_attribute("value") == "ann")
        page.sign_in("ann")
        assert page.status().startswith("1 labelled, 3 to go")
        time.sleep(0.6)
        page.key("3")
        page.wait.until(lambda d: page.status().startswith("2 labelled"))
        page.wait_playing()
        page.key("s")
        page.wait.until(lambda d: "1 skipped" in page.status())
        # 2 labelled of 4: the skipped one is not done, and the bar says so
        assert page.status().startswith("2 labelled, 2 to go")
        assert page.js("return $('bar').style.width") == "50%"
        page.wait.until(lambda d: len(page.js("return window.labelTimings")) >= 2)
        timings = page.js("return window.labelTimings")
        assert len(timings) == 2 and all(0 <= t < 5000 for t in timings)  # since the reload
    events = _events(tmp_path)
    assert [e["event"] for e in events] == ["label", "label", "undo", "label", "skip"]
    assert [(e["level"], e["driving"]) for e in events if e["event"] == "label"] == [
        (2, 1), (0, 0), (3, 1),
    ]  # fmt: skip
    assert events[1]["segment"] == events[3]["segment"]  # the undone one came back
    assert len({e["tab"] for e in events}) == 1  # the reload kept the tab
    assert main(["export", str(tmp_path)]) == 0
    rows = read_labels(tmp_path / "export" / "ann.csv", videos={"udacity-solidWhiteRight",
                                                                 "udacity-project-video-8s"})  # fmt: skip
    assert sum(r.complexity is not None for r in rows) == 2


def test_a_held_key_and_quick_presses_label_one_segment(driver, many, tmp_path) -> None:
    # a watching time the four quick presses stay inside even on a loaded machine
    with _serve(many, tmp_path, min_watch_s=5.0) as url:
        page = Page(driver, url)
        page.sign_in("ann")
        time.sleep(5.1)
        first = page.shown()["id"]
        page.hold("2", repeats=12)  # 1 press and 12 auto-repeats
        page.wait.until(lambda d: page.status().startswith("1 labelled"))
        assert page.status().startswith("1 labelled")
        shown = time.monotonic()
        for _ in range(4):  # fresh presses 150 ms apart: the next segment is not watched yet
            page.key("3")
            time.sleep(0.15)
        assert time.monotonic() - shown < 5.0, "the presses took longer than the watching time"
        assert page.status().startswith("1 labelled") and "watch the whole segment" in page.js(
            "return $('error').textContent"
        )
    events = _events(tmp_path)
    assert [(e["segment"], e["level"]) for e in events] == [(first, 2)]


def test_space_after_a_click_pauses_and_labels_nothing(driver, many, tmp_path) -> None:
    with _serve(many, tmp_path) as url:
        page = Page(driver, url)
        page.sign_in("ann")
        page.js("document.querySelector('#levels button[data-key=\"1\"]').click()")
        page.wait.until(lambda d: page.status().startswith("1 labelled"))
        page.wait_playing()
        assert page.js("return document.activeElement.tagName") == "BODY"  # the button let go
        page.key(" ")
        page.wait.until(lambda d: page.shown()["paused"])
        page.key(" ")
        page.wait.until(lambda d: not page.shown()["paused"])
        time.sleep(0.3)
        assert page.status().startswith("1 labelled")
    assert len(_events(tmp_path)) == 1


def test_the_video_controls_step_slow_down_and_enlarge(driver, real_dashcam_dir, tmp_path) -> None:
    with _serve(real_dashcam_dir, tmp_path) as url:
        page = Page(driver, url)
        page.sign_in("ann")
        page.key(" ")
        page.wait.until(lambda d: page.shown()["paused"])
        before = page.shown()["t"]
        page.key(".")
        page.wait.until(lambda d: abs(page.shown()["t"] - before - 1 / 30) < 0.01)
        page.key(",")
        page.key(",")
        page.wait.until(lambda d: abs(page.shown()["t"] - before + 1 / 30) < 0.01)
        page.key("h")
        assert page.shown()["rate"] == 0.5
        page.key("f")
        big = page.js("return $('player').getBoundingClientRect().width")
        assert page.js("return $('player').classList.contains('big')") and big > 900
        page.key("f")
        assert page.js("return $('player').getBoundingClientRect().width") <= 640
        assert page.status().startswith("0 labelled")


def test_everything_fits_a_1024x700_screen(driver, real_dashcam_dir, tmp_path) -> None:
    with _serve(real_dashcam_dir, tmp_path) as url:
        page = Page(driver, url)
        page.sign_in("ann")
        sizes = page.js(
            "return {w: innerWidth, h: innerHeight, bottoms: ['levels', 'actions', 'controls',"
            " 'screen', 'status'].map((id) => $(id).getBoundingClientRect().bottom),"
            " right: $('panel').getBoundingClientRect().right}"
        )
        assert (sizes["w"], sizes["h"]) == (1024, 700)
        assert max(sizes["bottoms"]) <= 700 and sizes["right"] <= 1024, sizes


def test_two_tabs_of_one_name_never_overwrite_each_other(driver, many, tmp_path) -> None:
    with _serve(many, tmp_path) as url:
        page = Page(driver, url)
        page.sign_in("ann")
        first_tab = driver.current_window_handle
        one = page.shown()["id"]
        driver.switch_to.new_window("tab")
        other = Page(driver, url)
        other.sign_in("ann")
        two = other.shown()["id"]
        assert two != one  # each tab holds its own segment
        other.key("4")
        other.wait.until(lambda d: other.status().startswith("1 labelled"))
        driver.switch_to.window(first_tab)
        page.wait_playing()
        assert page.shown()["id"] == one
        page.key("2")
        page.wait.until(lambda d: page.status().startswith("2 labelled"))
        page.key("u")  # undoes this tab's 2, not the other tab's 4
        page.wait.until(lambda d: page.status().startswith("1 labelled"))
        assert page.shown()["id"] == one
        driver.switch_to.new_window("tab")
        driver.close()
        driver.switch_to.window(first_tab)
    labels = {e["segment"]: e["level"] for e in _events(tmp_path) if e["event"] == "label"}
    undo = [e for e in _events(tmp_path) if e["event"] == "undo"]
    assert labels == {two: 4, one: 2} and len(undo) == 1
    assert undo[0]["tab"] == next(e["tab"] for e in _events(tmp_path) if e["segment"] == one)


class _SlowStrips(StripCache):
    """Strips that take ``delay_s`` each to render: a cold cache of long videos."""

    def __init__(self, folder: Path, delay_s: float) -> None:
        super().__init__(folder, workers=1)
        self.delay_s = delay_s

    def render(self, segment):
        time.sleep(self.delay_s)
        return super().render(segment)


def test_cold_strips_never_hold_the_video_or_an_answer(driver, many, tmp_path) -> None:
    strips = _SlowStrips(tmp_path / "strips", delay_s=3.0)
    with _serve(many, tmp_path, strips=strips, shared=0.0) as url:
        page = Page(driver, url)
        page.sign_in("ann")
        for k in range(4):  # each press: a new video, its strip seconds away
            page.wait_playing()
            page.key(str(k % 5))
            page.wait.until(lambda d, k=k: page.status().startswith(f"{k + 1} labelled"))
        answers = page.js("return window.answerTimings")
        shown = page.js("return window.labelTimings")
        assert page.js("return $('strip').classList.contains('loading')")  # still rendering
    assert len(answers) == 4 and max(answers) < 1500, answers  # strips take 3 s each
    assert len(shown) == 4 and max(shown) < 1500, shown
    assert len(_events(tmp_path)) == 4


def test_instructions_and_practice_come_first_and_stay_apart(driver, many, tmp_path) -> None:
    practice = {"clip0@0": (3, 1)}
    with _serve(many, tmp_path, practice=practice, min_watch_s=0.3) as url:
        page = Page(driver, url)
        page.sign_in("newcomer", start=False)
        text = page.js("return $('instructions').innerText")
        assert "How complex is the driving environment" in text and "not driving" in text
        assert "Space" in text and "undo your latest answer" in text and "0.3 s" in text
        assert "1 practice clip" in text
        page.js("$('start-practice').click()")
        page.wait_playing()
        time.sleep(0.4)
        page.key("1")
        page.wait.until(
            lambda d: (
                "the level agreed for this clip is 3" in page.js("return $('feedback').textContent")
            )
        )
        page.key("0")  # any level key: on to the campaign
        page.wait.until(lambda d: page.status().startswith("0 labelled, 7 to go"))
        page.wait_playing()
        assert page.shown()["id"] != "clip0@0"
    assert _events(tmp_path, "newcomer") == []
    (event,) = _events(tmp_path, "newcomer", "practice")
    assert (event["segment"], event["level"]) == ("clip0@0", 1)


def test_the_done_screen_undoes_after_a_reload_and_lists_answers(
    driver, real_dashcam_dir, tmp_path
):
    with _serve(real_dashcam_dir, tmp_path, shared=1.0) as url:
        page = Page(driver, url)
        page.sign_in("ann")
        for k in range(4):
            page.wait_playing()
            page.key(str(k))
            page.wait.until(lambda d, k=k: page.status().startswith(f"{k + 1} labelled"))
        page.wait.until(lambda d: not page.js("return $('done').hidden"))
        assert page.js("return !$('done-undo').hidden && $('done-undo').offsetHeight > 0")
        driver.refresh()
        page.sign_in("ann", start=False)
        page.wait.until(lambda d: not page.js("return $('done').hidden"))
        page.key("u")  # after a reload, U still undoes this tab's latest answer
        page.wait.until(lambda d: page.status().startswith("3 labelled"))
        page.wait_playing()
        page.key("4")
        page.wait.until(lambda d: page.status().startswith("4 labelled"))
        page.js("document.querySelector('#done [data-action=answers]').click()")
        page.wait.until(lambda d: page.js("return $('answer-list').tBodies[0].rows.length") == 4)
        page.js("$('answer-list').tBodies[0].rows[0].querySelector('button').click()")
        page.wait_playing()
        assert "Changing your answer (level 4)" in page.js("return $('mode').textContent")
        page.key("1")
        page.wait.until(lambda d: not page.js("return $('answers').hidden"))
        assert page.js("return $('answer-list').tBodies[0].rows[0].cells[1].textContent") == "1"
    events = _events(tmp_path)
    assert [e["event"] for e in events] == ["label"] * 4 + ["undo", "label", "label"]
    assert events[-1]["change"] is True and events[-1]["level"] == 1


def test_the_lead_settles_a_dispute_in_the_review_view(driver, real_dashcam_dir, tmp_path):
    from envcomplex.labels.log import VolunteerLog

    for name, level in (("ann", 0), ("bob", 4)):
        log = VolunteerLog(tmp_path / "logs", name)
        log.append({"event": "label", "segment": "udacity-solidWhiteRight@4", "level": level,
                    "driving": 1})  # fmt: skip
    with _serve(real_dashcam_dir, tmp_path, lead_token="lead-token-0123456789") as url:
        page = Page(driver, url + "review?lead=lead-token-0123456789")
        page.wait.until(
            lambda d: (
                "1 segments, 0 given a final level" in page.js("return $('summary').textContent")
            )
        )
        assert "ann 0, bob 4" in page.js("return $('review-levels').textContent")
        page.wait.until(lambda d: page.js("return $('review-video').readyState") >= 2)
        page.key("2")
        page.wait.until(
            lambda d: "1 given a final level" in page.js("return $('summary').textContent")
        )
        driver.get(url + "status")  # the cookie carries the lead's token
        page.wait.until(
            lambda d: (
                "1 to review, 1 of them reviewed" in page.js("return $('summary').textContent")
            )
        )
        assert page.js("return $('volunteers').tBodies[0].rows.length") == 2
    assert main(["merge", str(tmp_path)]) == 0
    assert "udacity-solidWhiteRight,4,8,2,1" in (tmp_path / "merged.csv").read_text()
