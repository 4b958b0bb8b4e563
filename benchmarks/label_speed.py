"""Label speed: key press to the next segment playing, in headless Chromium; server memory.

Ten copies of the 1280x720, 25 fps clip of ``../shared/data/real-dashcam`` (20 segments)
are served by ``python -m envcomplex.labels serve`` in a subprocess. One volunteer labels
them in the system's Chromium by key presses (label, label, undo, over and over, watching
each segment ``--dwell-s`` seconds); the page records, per press, the time until the first
frame of the next segment is presented (``requestVideoFrameCallback``). Target: a median
and p95 of at most 150 ms. Then ten simulated volunteers (HTTP clients in threads: a
session, the keyframe strip and 1 MiB of video per segment, an answer every 0.2 s) work at
once, and the server's resident memory (``VmRSS``, ``VmHWM`` of ``/proc``) is read.

    python -m benchmarks.label_speed --json docs/results/label_speed.json \\
        --screenshot docs/labelling.png
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np

from benchmarks._common import finish, parser
from envcomplex.cli import at_least, positive

CLIP = "udacity-project-video-8s.mp4"
DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "real-dashcam"


def _memory_kib(pid: int) -> dict[str, int]:
    text = Path(f"/proc/{pid}/status").read_text()
    return {
        k: int(re.search(rf"^{k}:\s+(\d+) kB", text, re.M).group(1)) for k in ("VmRSS", "VmHWM")
    }


def _post(base: str, path: str, body: dict) -> dict:
    request = urllib.request.Request(
        base + path, json.dumps(body).encode(), {"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(request, timeout=60) as response:
        return json.loads(response.read())


def _get(base: str, path: str, headers: dict | None = None) -> int:
    request = urllib.request.Request(base + path.lstrip("/"), headers=headers or {})
    with urllib.request.urlopen(request, timeout=60) as response:
        return len(response.read())


def _volunteer(base: str, name: str, pace_s: float, errors: list[str]) -> None:
    """One simulated volunteer: every segment's strip and video bytes, then a label."""
    try:
        state = _post(base, "api/session", {"volunteer": name})
        rng = np.random.default_rng(len(name))
        while state["next"] is not None:
            seg = state["next"]
            for k in range(12):
                _get(base, f"api/keyframe?segment={urllib.parse.quote(seg['id'])}&k={k}")
            _get(base, seg["video_url"], {"Range": "bytes=0-1048575"})
            time.sleep(pace_s)
            body = {"volunteer": name, "event": "label", "segment": seg["id"],
                    "level": int(rng.integers(0, 5)), "driving": 1}  # fmt: skip
            state = _post(base, "api/answer", body)
    except Exception as e:  # noqa: BLE001 - reported in the figures
        errors.append(f"{name}: {e!r}")


def _browser_run(base: str, presses: int, dwell_s: float, screenshot: Path | None) -> dict:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    from envcomplex.labels.browser import chromium_driver

    driver = chromium_driver()
    try:
        driver.get(base)
        driver.find_element(By.ID, "name").send_keys("timer\n")
        wait = WebDriverWait(driver, 30)
        shown = "[va, vb, vc].find((v) => !v.hidden)"
        wait.until(
            lambda d: d.execute_script(f"const v = {shown}; return v.readyState >= 3 && !v.paused")
        )
        time.sleep(dwell_s)
        body = driver.find_element(By.TAG_NAME, "body")
        kinds = []
        for i in range(presses):
            key = "u" if i % 3 == 2 else str(i % 5)
            n = driver.execute_script("return window.labelTimings.length")
            body.send_keys(key)
            wait.until(lambda d, n=n: d.execute_script("return window.labelTimings.length") > n)
            kinds.append("undo" if key == "u" else "label")
            if screenshot is not None and i == presses // 2:
                time.sleep(1.0)  # let the strip fill in
                screenshot.parent.mkdir(parents=True, exist_ok=True)
                driver.save_screenshot(str(screenshot))
            time.sleep(dwell_s)
        timings = driver.execute_script("return window.labelTimings")
    finally:
        driver.quit()
    return {"timings_ms": timings, "kinds": kinds}


def _commit() -> str | None:
    try:
        run = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True, text=True, cwd=Path(__file__).parent, check=True,
        )  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return None
    return run.stdout.strip()


def main(argv: list[str] | None = None) -> dict:
    p = parser("python -m benchmarks.label_speed", __doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=DATA, help="folder of the real dashcam clips")
    p.add_argument(
        "--copies", type=at_least(2), default=10, help="copies of the clip (2 segments each)"
    )
    p.add_argument(
        "--presses", type=at_least(1), default=45, help="key presses timed in the browser"
    )
    p.add_argument("--dwell-s", type=positive, default=0.6, help="watching time per segment [s]")
    p.add_argument(
        "--volunteers", type=at_least(1), default=10, help="simulated volunteers at once"
    )
    p.add_argument("--screenshot", type=Path, help="save a screenshot of the page here")
    args = p.parse_args(argv)
    from envcomplex.labels.browser import missing_browser

    if args.presses > 3 * (2 * args.copies - 2):  # 3 presses label one segment net
        p.error(f"--presses {args.presses} would label all {2 * args.copies} segments")
    reason = missing_browser()
    if reason is not None or not (args.data / CLIP).is_file():
        p.error(reason or f"{args.data / CLIP} not found")
    with tempfile.TemporaryDirectory() as tmp:
        videos = Path(tmp) / "videos"
        videos.mkdir()
        for k in range(args.copies):
            shutil.copy(args.data / CLIP, videos / f"clip-{k:02d}.mp4")
        command = [sys.executable, "-m", "envcomplex.labels", "serve", "--videos", str(videos),
                   "--out", str(Path(tmp) / "labels"), "--port", "0", "--shared", "0.2"]  # fmt: skip
        server = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
        )
        try:
            line = server.stdout.readline()
            base = re.search(r"open (http://\S+/)", line).group(1)
            idle = _memory_kib(server.pid)
            run = _browser_run(base, args.presses, args.dwell_s, args.screenshot)
            after_browser = _memory_kib(server.pid)
            errors: list[str] = []
            threads = [
                threading.Thread(target=_volunteer, args=(base, f"v{i:02d}", 0.2, errors))
                for i in range(args.volunteers)
            ]
            started = time.perf_counter()
            peak = 0
            for t in threads:
                t.start()
            while any(t.is_alive() for t in threads):
                peak = max(peak, _memory_kib(server.pid)["VmRSS"])
                time.sleep(0.1)
            crowd_s = time.perf_counter() - started
            crowd = _memory_kib(server.pid)
            logs = sorted((Path(tmp) / "labels" / "logs").glob("v*.jsonl"))
            answers = sum(len(p.read_text().splitlines()) for p in logs)
        finally:
            server.terminate()
            server.wait(timeout=10)
    timings = np.array(run["timings_ms"])
    kinds = np.array(run["kinds"][: len(timings)])
    figures = {
        "clip": f"{CLIP} (1280x720, 25 fps), {args.copies} copies, {2 * args.copies} segments",
        "presses": len(timings),
        "press_to_playing_median_ms": float(np.median(timings)),
        "press_to_playing_p95_ms": float(np.percentile(timings, 95)),
        "press_to_playing_max_ms": float(timings.max()),
        "label_median_ms": float(np.median(timings[kinds == "label"])),
        "undo_median_ms": float(np.median(timings[kinds == "undo"])),
        "target_ms": 150.0,
        "server_rss_idle_mib": idle["VmRSS"] / 1024,
        "server_rss_after_browser_mib": after_browser["VmRSS"] / 1024,
        "volunteers": args.volunteers,
        "server_rss_peak_with_volunteers_mib": max(peak, crowd["VmRSS"]) / 1024,
        "server_rss_after_volunteers_mib": crowd["VmRSS"] / 1024,
        "volunteer_answers_logged": answers,
        "volunteer_answers_expected": args.volunteers * 2 * args.copies,
        "volunteers_wall_s": crowd_s,
        "volunteer_errors": errors,
        "timings_ms": [round(t, 1) for t in timings.tolist()],
        "command": "python -m benchmarks.label_speed " + " ".join(argv or sys.argv[1:]),
        "date": time.strftime("%Y-%m-%d"),
        "commit": _commit(),
    }
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    main()
