"""Tests of the darknet backend on tiny Darknet networks written by the tests (real cv2.dnn)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from envcomplex.data.synthetic import write_tiny_darknet
from envcomplex.detection import Detector, make_detector
from envcomplex.detection.darknet import DarknetDetector


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    w = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    h = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - w * h
    return w * h / union


def test_known_network_gives_known_boxes(tmp_path: Path) -> None:
    """Every cell of the 16x16 grid predicts a one-cell 'car' box at sigmoid(3)^2."""
    paths = write_tiny_darknet(tmp_path, box_cells=1.0, class_index=1)
    det = make_detector("darknet", **paths, input_size="32", conf_threshold="0.5")
    assert isinstance(det, Detector) and det.needs_pixels
    frames = [np.zeros((48, 64, 3), np.uint8), np.full((720, 1280, 3), 90, np.uint8)]
    small, large = det.detect(frames)
    assert len(small) == len(large) == 256 and set(small.categories) == {"car"}
    sig = 1 / (1 + np.exp(-3.0))
    np.testing.assert_allclose(small.scores, sig * sig, rtol=1e-5)
    cells = {(round(float(x1) / 4), round(float(y1) / 3)) for x1, y1, _, _ in small.boxes}
    assert cells == {(i, j) for i in range(16) for j in range(16)}
    np.testing.assert_allclose(small.boxes[:, 2] - small.boxes[:, 0], 4.0, atol=1e-4)  # 64/16
    np.testing.assert_allclose(large.boxes[:, 3] - large.boxes[:, 1], 45.0, atol=1e-3)  # 720/16


def test_keep_aspect_runs_the_network_at_the_frame_shape(tmp_path: Path) -> None:
    """A 2:1 frame at input 64: a 32x16 grid of one-cell boxes, 2x2 px, not 32x32 of 2x1."""
    paths = write_tiny_darknet(tmp_path, box_cells=1.0, class_index=1)
    frame = np.zeros((32, 64, 3), np.uint8)
    (square,) = make_detector("darknet", **paths, input_size=64).detect([frame])
    det = make_detector("darknet", **paths, input_size=64, keep_aspect="true")
    assert det.config.keep_aspect is True and "aspect kept" in det.settings
    (kept,) = det.detect([frame])
    assert len(square) == 1024 and len(kept) == 512
    np.testing.assert_allclose(kept.boxes[:, 2] - kept.boxes[:, 0], 2.0, atol=1e-4)
    np.testing.assert_allclose(kept.boxes[:, 3] - kept.boxes[:, 1], 2.0, atol=1e-4)
    cfg = det.config
    assert cfg.network_size(1280, 720) == (64, 64)  # 36 rounded up to 64
    assert cfg.network_size(640, 320) == (64, 32)
    assert cfg.network_size(320, 640) == (32, 64)  # portrait: the longer side is 64
    square = make_detector("darknet", **paths, input_size=416).config
    assert square.network_size(1280, 720) == (416, 416)
    with pytest.raises(ValueError, match="keep_aspect must be true or false, got 'maybe'"):
        make_detector("darknet", **paths, keep_aspect="maybe")


def test_confidence_threshold_drops_weak_boxes(tmp_path: Path) -> None:
    paths = write_tiny_darknet(tmp_path, box_cells=1.0)
    det = make_detector("darknet", **paths, input_size=32, conf_threshold=0.95)
    assert [len(d) for d in det.detect([np.zeros((32, 32, 3), np.uint8)])] == [0]


def test_nms_removes_overlapping_boxes(tmp_path: Path) -> None:
    """Four-cell boxes on every cell overlap; after NMS no two exceed the IoU threshold."""
    paths = write_tiny_darknet(tmp_path, box_cells=4.0)
    det = make_detector("darknet", **paths, input_size=32, nms_threshold=0.3)
    (found,) = det.detect([np.zeros((64, 64, 3), np.uint8)])
    assert 4 <= len(found) < 256
    for i in range(len(found)):
        for j in range(i + 1, len(found)):
            assert _iou(found.boxes[i], found.boxes[j]) <= 0.3 + 1e-6
    assert (found.boxes >= 0).all() and (found.boxes <= 64).all()  # clipped to the frame


def test_batched_equals_one_frame_at_a_time(tmp_path: Path) -> None:
    paths = write_tiny_darknet(tmp_path, seed=2)
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (72, 128, 3), dtype=np.uint8) for _ in range(5)]
    frames.append(rng.integers(0, 255, (100, 60, 3), dtype=np.uint8))  # another size
    batched = DarknetDetector(**paths, input_size=64, conf_threshold=0.6, batch_size=4)
    single = DarknetDetector(**paths, input_size=64, conf_threshold=0.6, batch_size=1)
    got, want = batched.detect(frames), single.detect(frames)
    assert sum(len(d) for d in got) > 0
    for a, b in zip(got, want):
        assert a.categories == b.categories
        np.testing.assert_allclose(a.boxes, b.boxes, atol=1e-3)
        np.testing.assert_allclose(a.scores, b.scores, atol=1e-5)
    assert (got[5].boxes[:, [0, 2]] <= 60).all() and (got[5].boxes[:, [1, 3]] <= 100).all()


def test_bad_arguments_are_named(tmp_path: Path) -> None:
    paths = write_tiny_darknet(tmp_path)
    with pytest.raises(TypeError, match=r"unknown darknet argument\(s\) \['conf'\]"):
        make_detector("darknet", **paths, conf=0.3)
    with pytest.raises(TypeError, match=r"needs argument\(s\) \['weights'\]"):
        make_detector("darknet", cfg=paths["cfg"], names=paths["names"])
    with pytest.raises(ValueError, match="darknet weights: no such file"):
        make_detector("darknet", **{**paths, "weights": str(tmp_path / "yolov3.weights")})
    with pytest.raises(ValueError, match="conf_threshold must be float, got 'high'"):
        make_detector("darknet", **paths, conf_threshold="high")
    with pytest.raises(ValueError, match="multiple of 32"):
        make_detector("darknet", **paths, input_size=100)
    names = tmp_path / "two.names"
    names.write_text("a\nb\n")
    det = make_detector("darknet", **{**paths, "names": str(names)}, input_size=32)
    with pytest.raises(ValueError, match="predicts 3 classes but .*two.names lists 2"):
        det.detect([np.zeros((32, 32, 3), np.uint8)])
    broken = tmp_path / "broken.cfg"
    broken.write_text("[net]\nwidth=32\n[nonsense]\n")
    with pytest.raises(ValueError, match="OpenCV cannot load the Darknet network"):
        make_detector("darknet", **{**paths, "cfg": str(broken)})


def test_road_filter_drops_non_road_classes(tmp_path: Path) -> None:
    """A network that sees a kite everywhere: 'road' keeps nothing, 'all' keeps every box."""
    paths = write_tiny_darknet(
        tmp_path, names=("person", "car", "kite"), box_cells=1.0, class_index=2
    )
    frame = [np.zeros((32, 32, 3), np.uint8)]
    assert len(make_detector("darknet", **paths, input_size=32).detect(frame)[0]) == 0
    (found,) = make_detector("darknet", **paths, input_size=32, classes="all").detect(frame)
    assert len(found) == 256 and set(found.categories) == {"kite"}


def test_categories_come_out_canonical(tmp_path: Path) -> None:
    paths = write_tiny_darknet(tmp_path, names=("person", "motorbike", "dog"), box_cells=1.0)
    (found,) = make_detector("darknet", **paths, input_size=32).detect(
        [np.zeros((32, 32, 3), np.uint8)]
    )
    assert set(found.categories) == {"motorcycle"}


def test_bad_class_filter_is_rejected(tmp_path: Path) -> None:
    paths = write_tiny_darknet(tmp_path)
    with pytest.raises(ValueError, match="classes must be"):
        make_detector("darknet", **paths, classes=",")


def test_yolov3_tiny_finds_the_cars_of_a_real_freeway(
    yolov3_tiny_dir: Path, real_dashcam_dir: Path
) -> None:
    """The original YOLOv3-tiny (COCO) on real keyframes: cars, boxes inside the frame."""
    from envcomplex.data.keyframes import KeyframeReader

    det = make_detector("yolov3-tiny", model_dir=str(yolov3_tiny_dir))
    assert "yolov3-tiny" in det.description and "conf 0.25" in det.description
    assert det.config.network_size(960, 540) == (416, 256)  # the aspect kept
    (seg,) = KeyframeReader(real_dashcam_dir / "udacity-solidWhiteRight.mp4").segments([(4, 8)])
    found = det.detect(seg.frames)
    assert sum(len(d) > 0 for d in found) >= 10
    assert {c for d in found for c in d.categories} <= {"car", "truck", "bus"}
    for d in found:
        assert (d.boxes[:, :2] >= 0).all() and (d.boxes[:, 2] <= 960).all()


def test_yolov3_tiny_names_its_own_files(tmp_path: Path) -> None:
    from envcomplex.detection.fetch import FetchError

    with pytest.raises(FetchError, match=r"yolov3-tiny.weights.*envcomplex.detection.fetch"):
        make_detector("yolov3-tiny", model_dir=str(tmp_path))
    with pytest.raises(TypeError, match="brings its own cfg"):
        make_detector("yolov3-tiny", model_dir=str(tmp_path), cfg="x.cfg")


def test_yolov3_tiny_in_the_envs_pixel_path(yolov3_tiny_dir: Path) -> None:
    """The real detector on the simulator's dashcam: the env steps, observations in space."""
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers highway-fast-v0)

    from envcomplex.wrappers import ComplexityObservation

    detector = make_detector("yolov3-tiny", model_dir=str(yolov3_tiny_dir))
    env = ComplexityObservation(gym.make("highway-fast-v0"), detector=detector)
    obs, info = env.reset(seed=42)
    for _ in range(3):
        obs, *_, info = env.step(env.action_space.sample())
        assert obs in env.observation_space
    env.close()
