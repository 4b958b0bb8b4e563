"""Label speed: a key press to the next segment's first frame on screen, in headless Chromium.

A campaign where every segment is a new video: ``--videos`` 4.4 s H.264 clips, 1280x720,
cut from the real 8 s clip of ``../shared/data/real-dashcam`` at different offsets (with the
ffmpeg of the ``imageio-ffmpeg`` wheel), served by ``python -m envcomplex.labels serve`` in a
subprocess. One volunteer labels in the system's Chromium by real key presses (labels, and
an undo every ``--undo-every``), each once the segment has been shown for the campaign's
minimum watching time (``--watch-s``). The page records, per press, the time from the key
press to the first frame of the next segment presented (``requestVideoFrameCallback`` on
that segment's own element, its media time inside the segment), each answer request's round
trip, and how long each keyframe strip took to appear. Two runs: **cold** (a new campaign
folder: no strip rendered before the page asks) and **warm** (a second volunteer once every
strip is cached). Targets: median <= 150 ms and p95 <= 300 ms in both, and no answer request
over 200 ms. Then ten simulated volunteers (HTTP clients in threads: a session, each
segment's strip until it is there, 1 MiB of its video, an answer as soon as the watching
time allows) work at once,
and the server's resident memory (``VmRSS``, ``VmHWM`` of ``/proc``) is read.

    python -m benchmarks.label_speed --json docs/results/label_speed.json \\
        --screenshot docs/labelling.png
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
import urllib.request
from pathlib import Path

import numpy as np

from benchmarks._common import finish, parser
from envcomplex.cli import UsageError, at_least, positive, run

CLIP = "udacity-project-video-8s.mp4"
DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "real-dashcam"
TARGET_MEDIAN_MS, TARGET_P95_MS, TARGET_ANSWER_MS = 150.0, 300.0, 200.0


def _memory_kib(pid: int) -> dict[str, int]:
    text = Path(f"/proc/{pid}/status").read_text()
    return {
        k: int(re.search(rf"^{k}:\s+(\d+) kB", text, re.M).group(1)) for k in ("VmRSS", "VmHWM")
    }


def _post(base: str, path: str, body: dict) -> tuple[dict, float]:
    request = urllib.request.Request(
        base + path, json.dumps(body).encode(), {"Content-Type": "application/json"}
    )
    start = time.perf_counter()
    with urllib.request.urlopen(request, timeout=60) as response:
        return json.loads(response.read()), time.perf_counter() - start


def _get(base: str, path: str, headers: dict | None = None) -> int:
    request = urllib.request.Request(base + path.lstrip("/"), headers=headers or {})
    with urllib.request.urlopen(request, timeout=60) as response:
        return response.status


def _clips(ffmpeg: str, source: Path, folder: Path, n: int) -> None:
    """``n`` one-segment H.264 clips of ``source``, each from another offset."""
    folder.mkdir(parents=True)
    for k in range(n):
        offset = (k * 0.37) % 3.5
        subprocess.run([ffmpeg, "-hide_banner", "-loglevel", "error", "-y", "-ss", f"{offset:.2f}",
                        "-i", str(source), "-t", "4.4", "-an", "-c:v", "libx264", "-preset",
                        "veryfast", "-g", "25", str(folder / f"drive-{k:03d}.mp4")],
                       check=True)  # fmt: skip


def _volunteer(base: str, name: str, pace_s: float, slowest: list[float], errors: list[str]):
    """One simulated volunteer: every segment's strip and video bytes, then a label."""
    try:
        state, _ = _post(base, "api/session", {"volunteer": name, "tab": name})
        rng = np.random.default_rng(len(name))
        while state["next"] is not None:
            seg = state["next"]
            quoted = urllib.parse.quote(seg["id"])
            for _ in range(200):
                if _get(base, f"api/strip?segment={quoted}") == 200:
                    break
                time.sleep(0.25)
            _get(base, seg["video_url"], {"Range": "bytes=0-1048575"})
            time.sleep(pace_s)
            body = {"volunteer": name, "tab": name, "event": "label", "segment": seg["id"],
                    "level": int(rng.integers(0, 5)), "driving": 1}  # fmt: skip
            state, took = _post(base, "api/answer", body)
            slowest.append(took)
    except Exception as e:  # noqa: BLE001 - reported in the figures
        errors.append(f"{name}: {e!r}")


def _browser_run(base: str, name: str, presses: int, undo_every: int, screenshot: Path | None):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    from envcomplex.labels.browser import chromium_driver

    driver = chromium_driver()
    try:
        driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                               {"width": 1024, "height": 700, "deviceScaleFactor": 1, "mobile": False})  # fmt: skip
        driver.get(base)
        driver.find_element(By.ID, "name").send_keys(name + "\n")
        wait = WebDriverWait(driver, 60)
        wait.until(
            lambda d: d.execute_script("return !$('instructions').hidden || !$('work').hidden")
        )
        driver.execute_script("if (!$('instructions').hidden) $('start-labelling').click()")
        ready = "return state.firstFrameAt !== null && !state.busy && watchedEnough()"
        kinds = []
        for i in range(presses):
            wait.until(lambda d: d.execute_script(ready), message=f"press {i}: not watched")
            n = driver.execute_script("return window.labelTimings.length")
            key = "u" if undo_every and i % undo_every == undo_every - 1 else str(i % 5)
            for kind in ("keyDown", "keyUp"):
                driver.execute_cdp_cmd("Input.dispatchKeyEvent", {"type": kind, "key": key,
                                       "text": key if kind == "keyDown" else "", "code": "KeyU" if key == "u" else f"Digit{key}",
                                       "windowsVirtualKeyCode": ord(key.upper())})  # fmt: skip
            wait.until(lambda d, n=n: d.execute_script("return window.labelTimings.length") > n,
                       message=f"press {i}: no frame of the next segment")  # fmt: skip
            kinds.append("undo" if key == "u" else "label")
            if screenshot is not None and i == presses // 2:
                time.sleep(1.0)  # let the strip fill in
                screenshot.parent.mkdir(parents=True, exist_ok=True)
                driver.save_screenshot(str(screenshot))
        time.sleep(0.5)
        page = driver.execute_script(
            "return {shown: window.labelTimings, answers: window.answerTimings,"
            " strips: window.stripTimings}"
        )
    finally:
        driver.quit()
    return {**page, "kinds": kinds}


def _summary(run_: dict) -> dict:
    shown = np.array(run_["shown"])
    kinds = np.array(run_["kinds"][: len(shown)])
    answers = np.array(run_["answers"])
    strips = np.array(run_["strips"] or [np.nan])
    return {
        "presses": len(shown),
        "shown_median_ms": float(np.median(shown)),
        "shown_p95_ms": float(np.percentile(shown, 95)),
        "shown_max_ms": float(shown.max()),
        "label_median_ms": float(np.median(shown[kinds == "label"])),
        "undo_median_ms": float(np.median(shown[kinds == "undo"]))
        if (kinds == "undo").any()
        else None,
        "answer_requests": len(answers),
        "answer_median_ms": float(np.median(answers)),
        "answer_p95_ms": float(np.percentile(answers, 95)),
        "answer_max_ms": float(answers.max()),
        "strip_shown_median_ms": float(np.nanmedian(strips)),
        "strip_shown_max_ms": float(np.nanmax(strips)),
        "shown_ms": [round(t, 1) for t in shown.tolist()],
        "answers_ms": [round(t, 1) for t in answers.tolist()],
    }


def _commit() -> str | None:
    try:
        done = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True, text=True, cwd=Path(__file__).parent, check=True,
        )  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return None
    return done.stdout.strip()


def _build_parser():
    """The benchmark's arguments."""
    p = parser("python -m benchmarks.label_speed", __doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=DATA, help="folder of the real dashcam clips")
    p.add_argument("--videos", type=at_least(4), default=64, help="one-segment videos to serve")
    p.add_argument("--presses", type=at_least(2), default=56, help="key presses timed per run")
    p.add_argument(
        "--undo-every", type=at_least(0), default=7, help="every Nth press an undo (0: none)"
    )
    p.add_argument("--watch-s", type=positive, default=1.0, help="the minimum watching time [s]")
    p.add_argument(
        "--volunteers", type=at_least(1), default=10, help="simulated volunteers at once"
    )
    p.add_argument("--screenshot", type=Path, help="save a screenshot of the page here")
    return p


def _ffmpeg(args) -> str:
    """The ffmpeg that cuts the clips, once the browser, the clip and the settings are
    checked (each a usage error naming what is missing or wrong)."""
    from envcomplex.labels.browser import missing_browser

    reason = missing_browser()
    if reason is not None:
        raise UsageError(reason)
    if not (args.data / CLIP).is_file():
        raise UsageError(f"--data {args.data}: {CLIP} not found")
    labels_net = args.presses - (args.presses // args.undo_every if args.undo_every else 0)
    if labels_net >= args.videos:
        raise UsageError(f"--presses {args.presses} would label all {args.videos} videos")
    try:
        import imageio_ffmpeg
    except ImportError:
        raise UsageError(
            "the clips are cut with imageio-ffmpeg: pip install -e '.[test]'"
        ) from None
    return imageio_ffmpeg.get_ffmpeg_exe()


def _serve(videos: Path, out: Path, watch_s: float) -> subprocess.Popen:
    """``python -m envcomplex.labels serve`` of ``videos`` into ``out``, on a free port."""
    command = [sys.executable, "-m", "envcomplex.labels", "serve", "--videos", str(videos),
               "--out", str(out), "--port", "0", "--shared", "0", "--per-segment", "0",
               "--min-watch-s", f"{watch_s:g}"]  # fmt: skip
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)


def _wait_for_strips(base: str, n_videos: int) -> None:
    """Return once every video's keyframe strip is on disk (before the warm run)."""
    for k in range(n_videos):
        while _get(base, f"api/strip?segment=drive-{k:03d}%400") != 200:
            time.sleep(0.2)


def _crowd(base: str, pid: int, volunteers: int, watch_s: float) -> dict:
    """``volunteers`` simulated volunteers at once, the server's (pid ``pid``) memory read
    every 0.1 s: their answers' round trips, errors, the peak and final memory, the wall
    time."""
    errors: list[str] = []
    took: list[float] = []
    pace = watch_s + 0.05  # an answer as soon as the watching time allows
    threads = [
        threading.Thread(target=_volunteer, args=(base, f"v{i:02d}", pace, took, errors))
        for i in range(volunteers)
    ]
    started = time.perf_counter()
    peak = 0
    for t in threads:
        t.start()
    while any(t.is_alive() for t in threads):
        peak = max(peak, _memory_kib(pid)["VmRSS"])
        time.sleep(0.1)
    crowd_s = time.perf_counter() - started
    memory = _memory_kib(pid)
    return {"errors": errors, "took": took, "peak": peak, "seconds": crowd_s, "memory": memory}


def _figures(args, argv, cold: dict, warm: dict, memory: dict, crowd: dict, answers: int):
    """The figures of the two browser runs, the server's ``memory`` (idle and after the
    browser runs) and the crowd."""
    cold_s, warm_s = _summary(cold), _summary(warm)
    took, after_crowd_kib = crowd["took"], crowd["memory"]["VmRSS"]
    return {
        "clips": f"{args.videos} one-segment H.264 clips of {CLIP} (1280x720, 25 fps)",
        "watch_s": args.watch_s,
        **{f"cold_{k}": v for k, v in cold_s.items()},
        **{f"warm_{k}": v for k, v in warm_s.items()},
        "target_median_ms": TARGET_MEDIAN_MS,
        "target_p95_ms": TARGET_P95_MS,
        "target_answer_max_ms": TARGET_ANSWER_MS,
        "server_rss_idle_mib": memory["idle"]["VmRSS"] / 1024,
        "server_rss_after_browser_mib": memory["after_browser"]["VmRSS"] / 1024,
        "volunteers": args.volunteers,
        "server_rss_peak_with_volunteers_mib": max(crowd["peak"], after_crowd_kib) / 1024,
        "server_rss_after_volunteers_mib": after_crowd_kib / 1024,
        "volunteer_answers_logged": answers,
        "volunteer_answers_expected": args.volunteers * args.videos,
        "volunteer_answer_max_ms": 1e3 * max(took) if took else None,
        "volunteer_answer_p95_ms": 1e3 * float(np.percentile(took, 95)) if took else None,
        "volunteers_wall_s": crowd["seconds"],
        "volunteer_errors": crowd["errors"],
        "command": "python -m benchmarks.label_speed " + " ".join(argv or sys.argv[1:]),
        "date": time.strftime("%Y-%m-%d"),
        "commit": _commit(),
    }


def main(argv: list[str] | None = None) -> dict:
    args = _build_parser().parse_args(argv)
    ffmpeg = _ffmpeg(args)
    with tempfile.TemporaryDirectory() as tmp:
        videos = Path(tmp) / "videos"
        _clips(ffmpeg, args.data / CLIP, videos, args.videos)
        out = Path(tmp) / "labels"
        server = _serve(videos, out, args.watch_s)
        try:
            base = re.search(r"open (http://\S+/)", server.stdout.readline()).group(1)
            memory = {"idle": _memory_kib(server.pid)}
            cold = _browser_run(base, "cold", args.presses, args.undo_every, None)
            _wait_for_strips(base, args.videos)
            warm = _browser_run(base, "warm", args.presses, args.undo_every, args.screenshot)
            memory["after_browser"] = _memory_kib(server.pid)
            crowd = _crowd(base, server.pid, args.volunteers, args.watch_s)
            logs = sorted((out / "logs").glob("v*.jsonl"))
            answers = sum(len(p.read_text().splitlines()) for p in logs)
        finally:
            server.terminate()
            server.wait(timeout=10)
    figures = _figures(args, argv, cold, warm, memory, crowd, answers)
    figures["target_met"] = bool(
        all(figures[f"{r}_shown_median_ms"] <= TARGET_MEDIAN_MS for r in ("cold", "warm"))
        and all(figures[f"{r}_shown_p95_ms"] <= TARGET_P95_MS for r in ("cold", "warm"))
        and all(figures[f"{r}_answer_max_ms"] <= TARGET_ANSWER_MS for r in ("cold", "warm"))
    )
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    raise SystemExit(run(main))
