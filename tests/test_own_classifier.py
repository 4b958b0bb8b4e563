"""The whole path from one's own dashcam footage to one's own classifier, on real video.

Two volunteers label the two real clips of ``../shared/data/real-dashcam`` and four cuts of
them through the labelling app's HTTP API (a real server on a port); ``merge``; ``prepare
--videos`` with the real YOLOv3-tiny (one video with a dynamics CSV beside it, the others
without); ``train --init complexity-sim``; ``evaluate``; and ``predict --classifier`` with
the new weights, whose JSON and ``predict``'s first lines then say what they were trained
on, and which find none of their own training videos out of their reach.
"""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import urllib.request
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("flask")

from envcomplex.data.samples import SampleStore  # noqa: E402
from envcomplex.labels.app import ServeOptions, create_app  # noqa: E402
from envcomplex.labels.browser import serve_in_thread  # noqa: E402
from envcomplex.labels.campaign import CampaignSettings, save_campaign  # noqa: E402
from envcomplex.labels.cli import main as labels  # noqa: E402
from envcomplex.labels.segments import Catalogue  # noqa: E402


@pytest.fixture(scope="module")
def footage(tmp_path_factory, ffmpeg: str, real_dashcam_dir: Path) -> Path:
    """A user's folder: the two real clips and four 4.4 s cuts of them, in sub-folders."""
    root = tmp_path_factory.mktemp("footage")
    for clip in sorted(real_dashcam_dir.glob("*.mp4")):
        (root / "day1").mkdir(exist_ok=True)
        (root / "day1" / clip.name).write_bytes(clip.read_bytes())
        for k, start in enumerate((1.0, 3.0)):
            out = root / "day2" / f"{clip.stem}-cut{k}.mp4"
            out.parent.mkdir(exist_ok=True)
            subprocess.run([ffmpeg, "-hide_banner", "-loglevel", "error", "-y", "-ss", f"{start}",
                            "-i", str(clip), "-t", "4.4", "-an", "-c:v", "libx264", "-preset",
                            "ultrafast", str(out)], check=True)  # fmt: skip
    rows = [f"{t / 10:.1f},{40 + t / 10:.1f},0.3,0.0,0.01" for t in range(90)]
    (root / "day1" / "udacity-solidWhiteRight.dynamics.csv").write_text(
        "t_s,speed_kmh,a_x_mps2,a_y_mps2,yaw_rate_radps\n" + "\n".join(rows) + "\n"
    )
    return root


def _post(base: str, path: str, body: dict) -> dict:
    request = urllib.request.Request(
        base + path, json.dumps(body).encode(), {"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(request, timeout=60) as response:
        return json.loads(response.read())


def _quiet(main, argv: list[str]):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        result = main(argv)
    return result, out.getvalue()


def test_from_a_folder_of_real_video_to_ones_own_classifier(
    footage: Path, yolov3_tiny_dir: Path, tmp_path: Path
) -> None:
    from envcomplex.predict import main as predict
    from envcomplex.prepare import main as prepare
    from envcomplex.train import main as train

    # 1. two volunteers label every segment through the app's HTTP API
    campaign = tmp_path / "labels"
    catalogue = Catalogue.from_root(footage)
    assert len(catalogue.segments) == 8 and len(catalogue.videos) == 6
    settings = CampaignSettings(str(catalogue.root), 0, 0.5, per_segment=0)
    save_campaign(campaign, settings, catalogue)
    app = create_app(catalogue, campaign, settings, ServeOptions(min_watch_s=0))
    with serve_in_thread(app) as base:
        for name, shift in (("ann", 0), ("bob", 1)):
            state = _post(base, "api/session", {"volunteer": name, "tab": name})
            while state["next"] is not None:
                seg = state["next"]
                level = min(4, int(seg["start_s"] > 0) + (seg["video"].endswith("cut1")) + shift)
                state = _post(base, "api/answer", {"volunteer": name, "tab": name, "event": "label",
                                                   "segment": seg["id"], "level": level, "driving": 1})  # fmt: skip
    assert labels(["merge", str(campaign)]) == 0
    merged = campaign / "merged.csv"

    # 2. the folder of videos, as the app named them, into a sample store (the real YOLO)
    store_dir = tmp_path / "store"
    code, out = _quiet(prepare, ["--videos", str(footage), "--labels", str(merged),
                                 "--out", str(store_dir), "--detector", "yolov3-tiny",
                                 "--detector-arg", f"model_dir={yolov3_tiny_dir}", "--no-progress"])  # fmt: skip
    assert code == 0 and "2 of 8 samples have real dynamics (csv 2); 6 without" in out
    store = SampleStore(store_dir)
    assert len(store) == 8 and sorted(set(store.groups)) == sorted(catalogue.videos)
    assert sum(sum(store.meta(i)["n_boxes"]) for i in range(8)) > 40  # real cars, seen
    assert {c for i in range(8) for c in store.meta(i)["boxes"]} <= {"car", "truck"}

    # 3. fine-tune the simulator's weights on it; 4. evaluate the same configuration
    run = tmp_path / "run"
    # --init's own defaults (FINE_TUNE), but for the steps: 2 epochs of 8 samples, no more
    args = ["--data", str(store_dir), "--init", "complexity-sim", "--min-steps", "0",
            "--epochs", "2", "--threads", "2"]  # fmt: skip
    _, out = _quiet(train, [*args, "--out", str(run)])
    assert "dynamics: 2 of 8 samples have real dynamics" in out
    meta = json.loads((run / "model.json").read_text())
    tuned = meta["train_config"]
    assert (tuned["lr"], tuned["schedule"], tuned["val_fraction"]) == (3e-4, "cosine", 0.0)
    data = meta["training_data"]
    assert (
        data["segments"] == 8 and data["videos"] == 6 and data["base_weights"] == "complexity-sim"
    )
    assert data["labels_file"] == str(merged.resolve()) and data["store"] == str(
        store_dir.resolve()
    )
    assert data["dynamics_sources"] == {"csv": 2, "none": 6}
    assert (
        meta["trained_on"] != "simulator" and "fine-tuned from complexity-sim" in meta["trained_on"]
    )
    assert meta["reach"]["segments"] == 8 and set(meta["reach"]["classes"]) <= {"car", "truck"}
    from envcomplex.evaluate import main as evaluate

    _, out = _quiet(evaluate, [*args[:-4], "--epochs", "1", "--folds", "2", "--out",
                               str(tmp_path / "eval")])  # fmt: skip
    report = json.loads((tmp_path / "eval" / "report.json").read_text())
    assert report["samples"] == 8 and report["dynamics_sources"] == {"csv": 2, "none": 6}
    assert "dynamics: 2 of 8 samples" in out

    # 5. predict with the new weights: they say what they are, and know their own videos
    videos = sorted(str(p) for p in footage.rglob("*.mp4"))
    predicted = tmp_path / "predicted"
    code, out = _quiet(predict, [*videos, "--out", str(predicted), "--classifier",
                                 str(run / "model.safetensors"), "--detector-arg",
                                 f"model_dir={yolov3_tiny_dir}", "--no-video", "--no-progress"])  # fmt: skip
    assert code == 0
    lines = out.splitlines()
    assert lines[1] == f"classifier: {run / 'model.safetensors'} (trained on: {meta['trained_on']})"
    assert "simulator" not in lines[1] and not lines[2].startswith("note:")
    assert lines[2].startswith("reach: 8 training segments; classes car")
    for folder in predicted.iterdir():
        if not folder.is_dir():
            continue
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["classifier_trained_on"] == meta["trained_on"] and summary["warning"] is None
        assert summary["reach_checked"] and summary["out_of_reach"] == 0, folder.name
    rows = (predicted / "udacity-solidWhiteRight" / "segments.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert [r.split(",")[header.index("dynamics")] for r in rows[1:]] == ["csv", "csv"]
    assert all(r.split(",")[header.index("out_of_reach")] == "0" for r in rows[1:])
    probs = np.array([[float(v) for v in r.split(",")[3:8]] for r in rows[1:]])
    assert np.allclose(probs.sum(1), 1, atol=1e-5)
