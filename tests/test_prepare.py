"""Tests of python -m envcomplex.prepare on a small BDD100K-like tree with broken inputs."""

from __future__ import annotations

import csv
import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from envcomplex import prepare
from envcomplex.data.bdd import dynamics, estimate_frame, read_info
from envcomplex.data.keyframes import keyframe_indices
from envcomplex.data.samples import SampleStore
from envcomplex.data.synthetic import synthetic_info, write_tiny_darknet, write_video
from envcomplex.heatmap import heat_maps
from envcomplex.prepare import main, parse_detector_args

REPO = Path(__file__).resolve().parents[1]
SIZE = (128, 72)
FPS = 30.0


def _add(root: Path, name: str, video_s: float | None, info) -> None:
    """A video of ``video_s`` seconds (None: none) and an info file (dict, str or None)."""
    if video_s is not None:
        write_video(root / "videos" / "train" / f"{name}.mov", video_s, FPS, SIZE)
    if info is not None:
        path = root / "info" / "100k" / "train" / f"{name}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(info if isinstance(info, str) else json.dumps(info))


LABELS = """video,start_s,end_s,complexity,driving
ok,0,4,1,1
ok,4,8,3,0
ok,8,12,,
short,0,4,2,1
short,4,8,2,1
noinfo,0,4,0,1
empty,0,4,0,1
noloc,0,4,0,1
cut,0,4,4,1
lapse,0,4,1,1
"""


@pytest.fixture(scope="module")
def bdd(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("bdd")
    _add(root, "ok", 12.2, synthetic_info(12.2, seed=1))
    _add(root, "short", 6.0, synthetic_info(6.0, seed=2))
    _add(root, "noinfo", 4.2, None)
    _add(root, "empty", 4.2, "")
    no_locations = synthetic_info(4.2)
    del no_locations["locations"]
    _add(root, "noloc", 4.2, no_locations)
    _add(root, "cut", 4.2, synthetic_info(4.2))
    cut = root / "videos" / "train" / "cut.mov"
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size // 3])
    _add(root, "nolabel", 4.2, synthetic_info(4.2))
    _add(root, "lapse", 4.2, {**synthetic_info(4.2), "timelapse": True})
    (root / "labels.csv").write_text(LABELS)
    return root


def _skipped(store: Path) -> dict[tuple[str, str], str]:
    """``(video, start_s)`` -> the reason, of every row of ``skipped.csv``."""
    with open(store / "skipped.csv", newline="") as f:
        return {(r["item"], r["part"].split("-")[0]): r["reason"] for r in csv.DictReader(f)}


SOME_FAILED = 1  # the fixture's exit code: its video "cut" is unreadable, the others are in


def _run(bdd: Path, out: Path, *extra: str) -> int:
    return main(
        ["--bdd-root", str(bdd), "--labels", str(bdd / "labels.csv"), "--out", str(out)]
        + ["--no-progress", *extra]
    )


def test_prepare_builds_the_store_and_lists_every_skip(bdd: Path, tmp_path: Path) -> None:
    out = tmp_path / "store"
    assert _run(bdd, out) == 1  # a video failed (cut: unreadable); the others are in
    store = SampleStore(out)
    store.verify()
    # empty and noinfo have no dynamics: kept, with source "none"; ok 0..4, 4..8; short 0..4
    assert store.groups.tolist() == ["empty", "noinfo", "ok", "ok", "short"]
    assert store.labels.tolist() == [0, 0, 1, 3, 2]
    assert store.dynamics_sources.tolist() == ["none", "none", "info", "info", "info"]
    assert store.has_dynamics.tolist() == [False, False, True, True, True]
    assert not store[1].dynamics.any() and "no info file" in store.meta(1)["dynamics_note"]
    assert "empty" in store.meta(0)["dynamics_note"]
    assert store.spec.heatmap_shape == (12, 72, 128) and store.spec.dynamics_shape == (40, 4)
    meta = store.meta(3)
    assert (meta["video"], meta["start_s"], meta["end_s"], meta["driving"]) == ("ok", 4.0, 8.0, 0)
    assert meta["detector"] == "none" and meta["n_boxes"] == [0] * 12 and meta["boxes"] == {}
    assert meta["dynamics_source"] == "info" and "dynamics_note" not in meta
    assert meta["vehicle_frame"]["forward_method"] == "speed-fit"
    np.testing.assert_allclose(meta["vehicle_frame"]["forward"], [0, 0, -1], atol=0.05)
    assert "vehicle_frame" not in store.meta(1)  # no info file: no frame
    assert meta["frame_indices"] == keyframe_indices(4.0, 8.0, FPS).tolist()
    info = read_info(bdd / "info" / "100k" / "train" / "ok.json")
    np.testing.assert_allclose(
        store[3].dynamics, dynamics(info, 4.0, 8.0, 10.0, estimate_frame(info)), rtol=1e-6
    )
    assert not store[3].heatmaps.any()
    assert _skipped(out) == {
        ("cut", "0"): "unreadable video",
        ("lapse", "0"): "bad info",
        ("nolabel", ""): "unlabelled",
        ("noloc", "0"): "bad info",
        ("ok", "8"): "unlabelled",
        ("short", "4"): "too short",
    }
    attrs = store.attrs
    assert attrs["detector"] == "none" and attrs["detector_args"] == {}
    assert attrs["root"] == str(bdd.resolve()) and "envcomplex.prepare" in attrs["command"]
    assert attrs["layout"] == "bdd" and attrs["source"] == "video"
    settings = attrs["settings"]
    assert settings["accel_sign"] == -1.0 and settings["rate_hz"] == 10.0
    assert settings["n_keyframes"] == 12 and settings["segment_s"] == 4.0
    assert (
        settings["labels_sha256"] == hashlib.sha256((bdd / "labels.csv").read_bytes()).hexdigest()
    )
    with open(out / "skipped.csv", newline="") as f:
        outcomes = {r["item"]: r["outcome"] for r in csv.DictReader(f)}
    assert outcomes == {"cut": "failed", "lapse": "skipped", "nolabel": "skipped",
                        "noloc": "skipped", "ok": "skipped", "short": "skipped"}  # fmt: skip
    summary = json.loads((out / "prepare.json").read_text())
    assert summary["samples_written"] == 5 and summary["skipped"]["unlabelled"] == 2
    assert summary["videos_failed"] == ["cut"]
    assert summary["dynamics_sources"] == {"info": 3, "none": 2}


def test_require_dynamics_skips_videos_without(bdd: Path, tmp_path: Path) -> None:
    out = tmp_path / "store"
    assert _run(bdd, out, "--require-dynamics") == SOME_FAILED
    assert SampleStore(out).groups.tolist() == ["ok", "ok", "short"]
    skipped = _skipped(out)
    assert skipped[("noinfo", "0")] == "no dynamics" and skipped[("empty", "0")] == "no dynamics"


@pytest.mark.parametrize(
    ("extra", "named"),
    [
        (["--accel-sign", "1"], "accel_sign -1.0 (now 1.0)"),
        (["--rate-hz", "5"], "rate_hz 10.0 (now 5.0)"),
        (["--require-dynamics"], "require_dynamics false (now true)"),
        (["--detector", "darknet"], 'detector "none" (now "darknet")'),
    ],
)
def test_a_resume_with_other_settings_is_refused(
    bdd: Path, tmp_path: Path, capsys, extra, named
) -> None:
    out = tmp_path / "store"
    assert _run(bdd, out) == SOME_FAILED
    before = (out / "manifest.json").read_text()
    if extra[0] == "--detector":
        net = write_tiny_darknet(tmp_path / "net")
        extra = [*extra, *(f"--detector-arg={k}={v}" for k, v in net.items())]
    capsys.readouterr()
    assert _run(bdd, out, *extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {out} was made with other settings")
    assert named in err[0] and "use another --out" in err[0]
    assert (out / "manifest.json").read_text() == before  # nothing written


def test_fresh_makes_the_store_again_and_deletes_only_a_store(
    bdd: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "store"
    assert _run(bdd, out) == SOME_FAILED
    assert _run(bdd, out, "--accel-sign", "1") == 2  # refused without --fresh
    assert _run(bdd, out, "--accel-sign", "1", "--fresh") == SOME_FAILED
    assert SampleStore(out).attrs["settings"]["accel_sign"] == 1.0
    assert json.loads((out / "job.json").read_text())["settings"]["accel_sign"] == 1.0
    assert len(SampleStore(out)) == 5  # made again, not added to
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    capsys.readouterr()
    assert _run(bdd, mine, "--fresh") == 2
    assert "is not a folder this command made" in capsys.readouterr().err
    assert (mine / "notes.txt").read_text() == "keep me"


def test_edited_labels_are_another_setting(bdd: Path, tmp_path: Path, capsys) -> None:
    root = tmp_path / "bdd"
    shutil.copytree(bdd, root)
    out = tmp_path / "store"
    assert _run(root, out) == SOME_FAILED
    labels = root / "labels.csv"
    old = hashlib.sha256(labels.read_bytes()).hexdigest()
    labels.write_text(labels.read_text().replace("ok,0,4,1,1", "ok,0,4,2,1"))
    capsys.readouterr()
    assert _run(root, out) == 2
    err = capsys.readouterr().err
    assert f'labels_sha256 "{old[:60]}' in err and "(now " in err and "detector" not in err


def test_interrupted_run_resumes_and_refuses_another_detector(
    bdd: Path, tmp_path: Path, monkeypatch
) -> None:
    real = prepare.process_video

    def interrupted(video, *args):
        if video.name == "short":
            raise KeyboardInterrupt
        return real(video, *args)

    out = tmp_path / "store"
    monkeypatch.setattr(prepare, "process_video", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _run(bdd, out)
    assert len(SampleStore(out)) == 4  # empty's, noinfo's and ok's survived the interruption
    assert _skipped(out)[("noloc", "0")] == "bad info"
    monkeypatch.setattr(prepare, "process_video", real)
    assert _run(bdd, out) == SOME_FAILED
    summary = json.loads((out / "prepare.json").read_text())
    assert summary["videos_resumed"] == 3 and summary["samples_written"] == 1  # only short
    assert len(SampleStore(out)) == 5 and _skipped(out)[("short", "4")] == "too short"
    assert len(_skipped(out)) == 6  # no row lost or doubled across the two runs
    (tmp_path / "boxes").mkdir()
    args = ["--detector", "labels", "--detector-arg", f"boxes_dir={tmp_path / 'boxes'}"]
    assert _run(bdd, out, *args) == 2


KILL_BEFORE_MANIFEST = """
import os, signal, sys
from envcomplex import prepare
from envcomplex.data.samples import SampleWriter
real = SampleWriter._save
def save(self):
    if any(e["name"] == os.environ["KILL_AT"] for e in self._manifest["shards"]):
        os.kill(os.getpid(), signal.SIGKILL)  # the shard is on disk, the manifest is not
    return real(self)
SampleWriter._save = save
prepare.main(sys.argv[1:])
"""


def test_a_kill_between_a_shard_and_the_manifest_resumes_without_doubling(
    bdd: Path, tmp_path: Path
) -> None:
    import os
    import subprocess
    import sys

    out = tmp_path / "store"
    argv = ["--bdd-root", str(bdd), "--labels", str(bdd / "labels.csv"), "--out", str(out),
            "--no-progress"]  # fmt: skip
    env = {**os.environ, "KILL_AT": "ok"}
    killed = subprocess.run([sys.executable, "-c", KILL_BEFORE_MANIFEST, *argv], env=env)
    assert killed.returncode == -9
    assert (out / "ok").is_dir() and "ok" not in SampleStore(out).shard_names
    assert json.loads((out / "job.json").read_text())["command"] == "envcomplex.prepare"
    assert main(argv) == SOME_FAILED
    whole = tmp_path / "whole"
    assert _run(bdd, whole) == SOME_FAILED
    a, b = SampleStore(out), SampleStore(whole)
    assert a.shard_names == b.shard_names and a.labels.tolist() == b.labels.tolist()
    assert _skipped(out) == _skipped(whole)  # every row once


def test_a_store_made_before_job_records_resumes_with_its_rows(bdd: Path, tmp_path: Path) -> None:
    """A store of the version before ``job.json``: its settings are read from the manifest
    and its ``skipped.csv`` (``video, start_s, end_s, reason, detail``) kept, converted."""
    out = tmp_path / "store"
    assert _run(bdd, out) == SOME_FAILED
    now = _skipped(out)
    with open(out / "skipped.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    old = ["video,start_s,end_s,reason,detail"] + [
        ",".join([r["item"], *(r["part"].split("-") if r["part"] else ["", ""]),
                  r["reason"], '"' + r["detail"] + '"'])
        for r in rows
    ]  # fmt: skip
    (out / "skipped.csv").write_text("\n".join(old) + "\n")
    (out / "job.json").unlink()
    assert _run(bdd, out, "--accel-sign", "1") == 2  # the manifest's settings still hold
    assert _run(bdd, out) == SOME_FAILED
    assert _skipped(out) == now and (out / "job.json").is_file()


def test_labels_detector_heat_maps(bdd: Path, tmp_path: Path) -> None:
    root = tmp_path / "bdd"
    shutil.copytree(bdd, root)
    frames = [
        {
            "index": i,
            "labels": [{"category": "car", "box2d": {"x1": 10, "y1": 20, "x2": 60, "y2": 50}}],
        }
        for i in range(0, 400)
    ]
    (root / "boxes").mkdir()
    (root / "boxes" / "ok.json").write_text(json.dumps({"name": "ok", "frames": frames}))
    out = tmp_path / "store"
    assert _run(root, out, "--detector", "labels") == SOME_FAILED
    store = SampleStore(out)
    assert [store.meta(i)["video"] for i in range(len(store))] == ["ok", "ok"]
    assert store.meta(0)["n_boxes"] == [1] * 12
    want = heat_maps([[[10, 20, 60, 50]]] * 12, [["car"]] * 12, SIZE, (128, 72))
    np.testing.assert_allclose(store[0].heatmaps, want, rtol=1e-6)
    skipped = _skipped(out)
    assert skipped[("short", "0")] == "detector failure"  # no box file for it
    preview = cv2.imread(str(out / "previews" / "ok.png"))
    assert preview.shape == (180, 4 * 320, 3)  # four keyframes, each 320 px wide
    edge = preview[50, 25:150]  # the box's top edge, y = 20 px of 72 -> 50 of 180
    assert (edge[:, 1] > 200).mean() > 0.8 and (edge[:, [0, 2]] < 80).all(axis=1).mean() > 0.8
    assert sorted(p.name for p in (out / "previews").iterdir()) == ["ok.png"]
    assert store.attrs["detector_args"] == {"boxes_dir": str(root / "boxes")}


def test_darknet_through_the_command_line(bdd: Path, tmp_path: Path) -> None:
    net = write_tiny_darknet(tmp_path / "net", box_cells=1.0)
    out = tmp_path / "store"
    args = [f"--detector-arg={k}={v}" for k, v in net.items()] + ["--detector-arg=input_size=32"]
    assert _run(bdd, out, "--detector", "darknet", *args) == SOME_FAILED
    store = SampleStore(out)
    assert len(store) == 5 and store.meta(0)["n_boxes"] == [256] * 12
    assert store[0].heatmaps.min() > 0  # one box on every cell
    assert store.attrs["detector_args"]["input_size"] == "32"
    assert _run(bdd, tmp_path / "s2", "--detector", "darknet", "--detector-arg=conf=1") == 2


def test_two_spawned_workers_give_the_same_store(bdd: Path, tmp_path: Path) -> None:
    assert _run(bdd, tmp_path / "one") == SOME_FAILED
    assert _run(bdd, tmp_path / "two", "--workers", "2") == SOME_FAILED
    one, two = SampleStore(tmp_path / "one"), SampleStore(tmp_path / "two")
    assert one.shard_names == two.shard_names and one.labels.tolist() == two.labels.tolist()
    for a, b in zip(one.batch(range(len(one))), two.batch(range(len(two)))):
        np.testing.assert_array_equal(a, b)
    assert _skipped(tmp_path / "one") == _skipped(tmp_path / "two")


def test_split_selects_videos_while_labels_span_all(bdd: Path, tmp_path: Path) -> None:
    root = tmp_path / "bdd"
    shutil.copytree(bdd, root)
    val = root / "videos" / "val"
    val.mkdir()
    shutil.move(root / "videos" / "train" / "short.mov", val / "short.mov")
    assert _run(root, tmp_path / "store", "--split", "train") == SOME_FAILED
    store = SampleStore(tmp_path / "store")
    assert set(store.groups.tolist()) == {"empty", "noinfo", "ok"} and "short" not in {
        v for v, _ in _skipped(tmp_path / "store")
    }


def test_nothing_processed_is_a_failure(bdd: Path, tmp_path: Path) -> None:
    root = tmp_path / "bdd"
    _add(root, "cut", 4.2, synthetic_info(4.2))
    (root / "videos" / "train" / "cut.mov").write_bytes(b"\x00" * 64)
    (root / "labels.csv").write_text("video,start_s,end_s,complexity,driving\ncut,0,4,1,1\n")
    assert _run(root, tmp_path / "store") == 1
    assert _skipped(tmp_path / "store") == {("cut", "0"): "unreadable video"}


def test_bad_labels_and_arguments(bdd: Path, tmp_path: Path, capsys) -> None:
    labels = tmp_path / "labels.csv"
    labels.write_text("video,start_s,end_s,complexity,driving\nok,0,4,1,1\nok,0,4,9,1\n")
    code = main(["--bdd-root", str(bdd), "--labels", str(labels), "--out", str(tmp_path / "s")])
    assert code == 2 and "labels.csv:3: complexity 9 outside 0..4" in capsys.readouterr().err
    with pytest.raises(ValueError, match="'cfg' is not K=V"):
        parse_detector_args(["cfg"])


def test_help() -> None:
    run = subprocess.run(
        [sys.executable, "-m", "envcomplex.prepare", "--help"],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert run.returncode == 0 and "--detector-arg" in run.stdout and "--workers" in run.stdout


def test_real_20_second_clip_gives_five_samples(bdd_info_dir: Path, tmp_path: Path) -> None:
    """A real BDD100K info file of a 20 s clip, with a video of that length."""
    name = "01b0505f-5f564e84"
    root = tmp_path / "bdd"
    info_path = root / "info" / "train" / f"{name}.json"
    info_path.parent.mkdir(parents=True)
    shutil.copy(bdd_info_dir / f"{name}.json", info_path)
    info = read_info(info_path)
    write_video(root / "videos" / "train" / f"{name}.mov", info.duration_s, FPS, (64, 36))
    assert prepare_labels_template(root) == 5
    rows = (root / "labels.csv").read_text().splitlines()
    filled = [rows[0]] + [f"{r[:-1]}{k % 5},{int(k < 3)}" for k, r in enumerate(rows[1:])]
    (root / "labels.csv").write_text("\n".join(filled) + "\n")
    assert _run(root, tmp_path / "store") == 0
    store = SampleStore(tmp_path / "store")
    assert len(store) == 5 and store.labels.tolist() == [0, 1, 2, 3, 4]
    assert [store.meta(i)["driving"] for i in range(5)] == [1, 1, 1, 0, 0]
    frame = estimate_frame(info)
    np.testing.assert_allclose(store[4].dynamics, dynamics(info, 16.0, 20.0, 10.0, frame))
    assert store[4].dynamics[-1, 1] > 3.0  # the car pulls away at the end of this clip


def prepare_labels_template(root: Path) -> int:
    from envcomplex.data.labels import write_template

    return write_template(root, root / "labels.csv")[1]


def test_real_clips_and_real_detector_give_a_valid_store(
    video_variants: dict[str, Path], yolov3_tiny_dir: Path, bdd_info_dir: Path, tmp_path: Path
) -> None:
    """Real dashcam pixels (a .mov at 25 fps and an .mp4 at 29.97 fps, both with audio)
    through the real YOLOv3-tiny, each paired with a real 40 s BDD100K info file."""
    root = tmp_path / "bdd"
    infos = sorted(p for p in bdd_info_dir.glob("*.json") if p.stat().st_size > 400_000)[:2]
    rows = []
    for (video, suffix), info in zip([("clip", ".mov"), ("ntsc", ".mp4")], infos, strict=True):
        name = info.stem
        (root / "videos" / "train").mkdir(parents=True, exist_ok=True)
        (root / "info" / "train").mkdir(parents=True, exist_ok=True)
        shutil.copy(video_variants[video], root / "videos" / "train" / f"{name}{suffix}")
        shutil.copy(info, root / "info" / "train" / f"{name}.json")
        rows += [f"{name},0,4,1,1", f"{name},4,8,2,1"]  # the 5 s clips have no 4..8 s
    labels = tmp_path / "labels.csv"
    labels.write_text("video,start_s,end_s,complexity,driving\n" + "\n".join(rows) + "\n")
    out = tmp_path / "store"
    argv = ["--bdd-root", str(root), "--labels", str(labels), "--out", str(out), "--no-progress",
            "--detector", "yolov3-tiny", "--detector-arg", f"model_dir={yolov3_tiny_dir}"]  # fmt: skip
    assert main(argv) == 0
    store = SampleStore(out)
    store.verify()
    assert len(store) == 2
    sizes = {tuple(store.meta(i)["image_size"]) for i in range(len(store))}
    assert sizes == {(960, 540), (640, 360)}
    for i in range(len(store)):
        sample = store[i]
        assert sample.heatmaps.shape == (12, 72, 128) and sample.dynamics.shape == (40, 4)
        assert sum(n > 0 for n in store.meta(i)["n_boxes"]) >= 9  # cars ahead in most keyframes
        assert sample.heatmaps.sum() > 0 and np.isfinite(sample.dynamics).all()
    with open(out / "skipped.csv", newline="") as f:
        skipped = list(csv.DictReader(f))
    assert sorted(r["reason"] for r in skipped) == ["too short", "too short"]


def _csv(path: Path, duration_s: float, header: str, row) -> Path:
    """A dynamics CSV of ``duration_s`` at 25 Hz: ``row(t)`` gives each line's values."""
    lines = [header] + [",".join(f"{v:g}" for v in row(t)) for t in np.arange(0, duration_s, 0.04)]
    path.write_text("# logged by a phone app\n" + "\n".join(lines) + "\n")
    return path


def test_a_plain_folder_of_videos_with_info_csv_or_nothing(tmp_path: Path, capsys) -> None:
    root = tmp_path / "mine"
    write_video(root / "a" / "first.mp4", 8.2, FPS, SIZE, seed=1)
    (root / "a" / "first.json").write_text(json.dumps(synthetic_info(8.2, seed=1)))
    write_video(root / "b" / "deeper" / "second.mov", 8.2, FPS, SIZE, seed=2)
    _csv(root / "b" / "deeper" / "second.dynamics.csv", 8.2,
         "t_ms,speed_kmh,a_x_g,a_y_mps2,yaw_rate_degps,latitude",
         lambda t: (1000 * t, 36.0, 0.1, -0.5, 9.0, 40.7))  # fmt: skip
    write_video(root / "third.mp4", 8.2, FPS, SIZE, seed=3)
    labels = tmp_path / "labels.csv"
    rows = [f"{v},{a},{a + 4},{k % 5},1" for k, (v, a) in enumerate(
        (v, a) for v in ("first", "second", "third") for a in (0, 4))]  # fmt: skip
    labels.write_text("video,start_s,end_s,complexity,driving\n" + "\n".join(rows) + "\n")
    out = tmp_path / "store"
    argv = ["--videos", str(root), "--labels", str(labels), "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    assert "4 of 6 samples have real dynamics (csv 2, info 2); 2 without" in capsys.readouterr().out
    store = SampleStore(out)
    assert store.groups.tolist() == ["first", "first", "second", "second", "third", "third"]
    assert store.dynamics_sources.tolist() == ["info", "info", "csv", "csv", "none", "none"]
    assert [store.meta(i)["split"] for i in (0, 2, 4)] == ["a", "b/deeper", ""]
    csv_dyn = store[2].dynamics  # [a_x, v, a_y, yaw_rate] in SI, from the stated units
    np.testing.assert_allclose(csv_dyn[:, 0], 0.1 * 9.80665, rtol=1e-5)
    np.testing.assert_allclose(csv_dyn[:, 1], 10.0, rtol=1e-5)
    np.testing.assert_allclose(csv_dyn[:, 2], -0.5, rtol=1e-5)
    np.testing.assert_allclose(csv_dyn[:, 3], np.radians(9.0), rtol=1e-5)
    info = read_info(root / "a" / "first.json")
    np.testing.assert_allclose(store[1].dynamics, dynamics(info, 4, 8, 10.0, estimate_frame(info)))
    assert store.attrs["layout"] == "folder" and store.attrs["root"] == str(root.resolve())


def test_a_broken_dynamics_csv_skips_its_video_and_names_the_line(tmp_path: Path) -> None:
    root = tmp_path / "mine"
    write_video(root / "clip.mp4", 4.2, FPS, SIZE)
    (root / "clip.dynamics.csv").write_text("t_s,speed_mps,a_x_mps2,a_y_mps2,yaw_rate_radps\n"
                                            "0,1,0,0,0\n0.5,fast,0,0,0\n")  # fmt: skip
    labels = tmp_path / "labels.csv"
    labels.write_text("video,start_s,end_s,complexity,driving\nclip,0,4,1,1\n")
    out = tmp_path / "store"
    argv = ["--videos", str(root), "--labels", str(labels), "--out", str(out), "--no-progress"]
    assert main(argv) == 1  # nothing in the store
    with open(out / "skipped.csv", newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert (
        row["reason"] == "bad dynamics" and "clip.dynamics.csv:3: speed_mps 'fast'" in row["detail"]
    )


def test_two_videos_of_one_name_in_a_folder_are_bad_input(tmp_path: Path, capsys) -> None:
    root = tmp_path / "mine"
    write_video(root / "day1" / "clip.mp4", 4.2, FPS, SIZE)
    write_video(root / "day2" / "clip.mov", 4.2, FPS, SIZE)
    labels = tmp_path / "labels.csv"
    labels.write_text("video,start_s,end_s,complexity,driving\nclip,0,4,1,1\n")
    argv = ["--videos", str(root), "--labels", str(labels), "--out", str(tmp_path / "s")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "video name 'clip' also at" in err[0]
