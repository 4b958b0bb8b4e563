"""record: the mosaic video and PNG."""

from __future__ import annotations

import cv2
import numpy as np

from envcomplex.sim import record


def test_video_has_one_frame_per_simulation_step(tmp_path):
    out = record.main(["--seconds", "2", "--sim-hz", "5", "--out", str(tmp_path / "demo.mp4")])
    cap = cv2.VideoCapture(str(out))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    assert len(frames) == 1 + 2 * 5  # reset + every simulation step of 2 policy steps
    assert frames[0].shape == (720, 1280, 3)
    assert not list(tmp_path.glob("*tmp*"))


def test_png_mosaic(tmp_path):
    out = record.main(
        [
            "--env",
            "roundabout-v0",
            "--seconds",
            "1",
            "--condition",
            "night",
            "--png",
            "--out",
            str(tmp_path / "one.png"),
        ]
    )
    img = cv2.imread(str(out))
    assert out.suffix == ".png" and img.shape == (720, 1280, 3)
    top_down = img[360:, :640]
    assert top_down.mean() > 20  # highway-env's view is drawn (not black: no SDL dummy driver)
    assert img[:360, :640].mean() < img[360:, :640].mean()  # the night dashcam is dark


def test_dynamics_panel_shows_values():
    panel = record.dynamics_panel(
        np.array([[0.0, 20.0, 0.0, 0.0], [1.0, 21.0, -0.5, 0.1]]), 640, 360, 5
    )
    assert panel.shape == (360, 640, 3) and (panel > 200).any()
