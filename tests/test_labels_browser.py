"""The labelling page in a real browser: the system's headless Chromium, via Selenium."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("flask")

from envcomplex.data.labels import read_labels  # noqa: E402
from envcomplex.labels.app import create_app  # noqa: E402
from envcomplex.labels.browser import chromium_driver, missing_browser, serve_in_thread  # noqa: E402
from envcomplex.labels.campaign import CampaignSettings, save_campaign  # noqa: E402
from envcomplex.labels.cli import main  # noqa: E402
from envcomplex.labels.segments import Catalogue  # noqa: E402

pytestmark = pytest.mark.skipif(
    missing_browser() is not None, reason=f"browser test: {missing_browser()}"
)


def test_label_by_keys_undo_reload_resume_and_export(real_dashcam_dir, tmp_path) -> None:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    catalogue = Catalogue.from_root(real_dashcam_dir)
    settings = CampaignSettings(str(catalogue.root), 0, 0.5)
    save_campaign(tmp_path, settings, catalogue)
    driver = chromium_driver()
    wait = WebDriverWait(driver, 15)

    def status() -> str:
        return driver.find_element(By.ID, "status").text

    def press(key: str, expect: str) -> None:
        driver.find_element(By.TAG_NAME, "body").send_keys(key)
        wait.until(lambda d: status().startswith(expect), message=f"after {key}: {status()}")

    def playing() -> dict:
        return driver.execute_script(
            "const v = [va, vb, vc].find((v) => !v.hidden);"
            "return {t: v.currentTime, paused: v.paused, width: v.videoWidth,"
            " start: v.segment.start_s, end: v.segment.end_s};"
        )

    try:
        with serve_in_thread(create_app(catalogue, tmp_path, settings)) as url:
            driver.get(url)
            driver.find_element(By.ID, "name").send_keys("ann\n")
            press("", "0 labelled, 0 skipped of 4")
            wait.until(lambda d: playing()["t"] > playing()["start"] + 0.2)
            video = playing()
            assert not video["paused"] and video["width"] in (960, 1280)
            assert video["start"] - 0.1 <= video["t"] <= video["end"]
            strip = driver.find_elements(By.CSS_SELECTOR, "#strip img")
            assert len(strip) == 12
            wait.until(lambda d: all(i.get_property("naturalWidth") == 160 for i in strip))
            press("2", "1 labelled")
            press("d", "1 labelled")  # not driving, for the next label
            press("0", "2 labelled")
            press("u", "1 labelled")  # undoes the 0
            driver.refresh()  # the name is remembered; the log says where to go on
            wait.until(lambda d: d.find_element(By.ID, "name").get_attribute("value") == "ann")
            driver.find_element(By.ID, "begin").click()
            press("", "1 labelled, 0 skipped of 4")

            # a timing is taken when the next segment's first frame is shown, which may come
            # after the status line changes; a key pressed before then starts a new timing
            def timed(n: int) -> list:
                js = "return window.labelTimings"
                wait.until(lambda d: len(d.execute_script(js)) >= n, message=f"{n} timings")
                return driver.execute_script(js)

            press("3", "2 labelled")
            timed(1)
            press("s", "2 labelled, 1 skipped")
            timings = timed(2)
            assert len(timings) == 2 and all(0 <= t < 5000 for t in timings)  # since reload
    finally:
        driver.quit()
    events = [json.loads(x) for x in (tmp_path / "logs" / "ann.jsonl").read_text().splitlines()]
    assert [e["event"] for e in events] == ["label", "label", "undo", "label", "skip"]
    assert [(e["level"], e["driving"]) for e in events if e["event"] == "label"] == [
        (2, 1), (0, 0), (3, 1),
    ]  # fmt: skip
    assert events[1]["segment"] == events[3]["segment"]  # the undone one came back
    assert main(["export", str(tmp_path)]) == 0
    rows = read_labels(tmp_path / "export" / "ann.csv", videos=set(catalogue.videos))
    labelled = {
        (r.video, r.start_s): (r.complexity, r.driving) for r in rows if r.complexity is not None
    }
    video, start = events[0]["segment"].split("@")
    assert len(rows) == 4 and len(labelled) == 2 and labelled[(video, float(start))] == (2, 1)
