"""The compact YOLO: shapes, decoding, letterbox, NMS, loss, config and weights handling."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from envcomplex.sim.detectors.train_yolo import yolo_loss
from envcomplex.sim.detectors.yolo import (
    SHIPPED_WEIGHTS,
    YoloConfig,
    YoloDetector,
    YoloNet,
    decode,
    letterbox,
    load_model,
    native_bfloat16,
    postprocess,
    resolve_precision,
    to_input_boxes,
    zoom_window,
)

TINY = YoloConfig(input_width=64, input_height=32, widths=(4, 8, 8, 16, 16), blocks=(0, 1, 1, 1, 1))


def test_output_shapes_per_scale():
    net = YoloNet(TINY)
    outs = net(torch.zeros(2, 3, 32, 64))
    assert [tuple(o.shape) for o in outs] == [(2, 3, 4, 8, 7), (2, 3, 2, 4, 7), (2, 3, 1, 2, 7)]


def test_default_size_is_compact():
    n = sum(p.numel() for p in YoloNet(YoloConfig()).parameters())
    assert 300_000 <= n <= 2_000_000


def test_decode_of_zero_logits():
    outs = [torch.zeros(1, 3, 4, 8, 7), torch.zeros(1, 3, 2, 4, 7), torch.zeros(1, 3, 1, 2, 7)]
    dec = decode(outs, TINY)
    assert dec.shape == (1, 3 * (32 + 8 + 2), 7)
    # sigmoid(0) = 0.5: centre at the middle of its cell, size exactly the anchor
    np.testing.assert_allclose(dec[0, 0, :4].numpy(), [4.0, 4.0, *TINY.anchors[0]])
    second_cell = dec[0, 1, :2].numpy()  # anchor 0, row 0, column 1
    np.testing.assert_allclose(second_cell, [12.0, 4.0])
    assert torch.all(dec[..., 4:] == 0.5)


def test_letterbox_geometry():
    frame = np.full((360, 640, 3), 200, np.uint8)
    img, scale, px, py = letterbox(frame, 320, 192)
    assert img.shape == (192, 320, 3) and scale == 0.5 and (px, py) == (0, 6)
    assert (img[:6] == 114).all() and (img[6:186] == 200).all() and (img[186:] == 114).all()


def test_letterbox_crops_the_sky():
    frame = np.full((360, 640, 3), 200, np.uint8)
    frame[:104] = 50  # the sky the network does not see
    img, scale, ox, oy = letterbox(frame, 320, 128, 104 / 360)
    assert img.shape == (128, 320, 3) and scale == 0.5 and (ox, oy) == (0.0, -52.0)
    assert (img == 200).all()
    small, scale, ox, oy = letterbox(frame[::2, ::2].copy(), 320, 128, 104 / 360)
    assert scale == 1.0 and oy == -52.0 and (small == 200).all()  # 320x180: no resize
    import cv2

    odd = np.random.default_rng(0).integers(0, 256, (270, 480, 3), dtype=np.uint8)
    img, scale, _, _ = letterbox(odd, 320, 128, 78 / 270)  # shrunk by 2/3: area-averaged
    want = cv2.resize(odd[78:], (320, 128), interpolation=cv2.INTER_AREA)
    np.testing.assert_array_equal(img, want)


def test_to_input_boxes_maps_and_clips():
    boxes = np.array([[100, 200, 140, 240], [100, 40, 140, 120], [0, 10, 50, 60]], np.float32)
    out, keep = to_input_boxes(boxes, 0.5, 0.0, -52.0, 320, 128)
    np.testing.assert_allclose(out[0], [50, 48, 70, 68])
    np.testing.assert_allclose(out[1], [50, 0, 70, 8])  # reaching above the crop: clipped
    assert keep.tolist() == [True, True, False]  # wholly above it: gone


def test_postprocess_nms_is_class_aware():
    # [cx, cy, w, h, obj, p_car, p_obstacle]
    pred = torch.tensor(
        [
            [
                [20, 20, 10, 10, 0.9, 0.9, 0.1],
                [21, 20, 10, 10, 0.8, 0.9, 0.1],
                [20, 20, 10, 10, 0.9, 0.1, 0.9],
                [60, 20, 10, 10, 0.1, 0.5, 0.1],
            ]
        ]
    )
    boxes, cls, score = postprocess(pred, ("car", "obstacle"), 0.25, 0.45)[0]
    assert sorted(cls.tolist()) == [0, 1]  # the overlapping car is suppressed, the obstacle kept
    np.testing.assert_allclose(boxes[np.argmax(score)], [15, 15, 25, 25])


def test_loss_falls_when_fitting_one_batch():
    torch.manual_seed(0)
    net = YoloNet(TINY)
    x = torch.rand(2, 3, 32, 64)
    targets = torch.tensor([[0, 0, 20.0, 16.0, 12.0, 8.0], [1, 1, 40.0, 10.0, 6.0, 4.0]])
    opt = torch.optim.Adam(net.parameters(), 1e-2)
    losses = []
    for _ in range(40):
        loss, parts = yolo_loss(net(x), targets, TINY)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert set(parts) == {"box", "obj", "cls"}
    assert losses[-1] < 0.5 * losses[0]


def test_config_round_trip_and_unknown_keys():
    cfg = YoloConfig()
    assert YoloConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    with pytest.raises(ValueError, match="achors"):
        YoloConfig.from_dict({"achors": []})
    with pytest.raises(ValueError, match="multiples of 32"):
        YoloConfig(input_width=100)


def test_config_without_crop_is_a_whole_frame_one():
    old = {k: v for k, v in YoloConfig(input_height=192).to_dict().items() if k != "crop_top"}
    assert YoloConfig.from_dict(old).crop_top == 0.0  # weights trained before the crop
    with pytest.raises(ValueError, match="crop_top"):
        YoloConfig(crop_top=1.0)


def _save_tiny(path, frame_sizes=None):
    from safetensors.torch import save_file

    meta = {"config": TINY.to_dict(), "runs": [{"command": "made here", "first_epoch": 1}]}
    if frame_sizes is not None:
        meta["frame_sizes"] = frame_sizes
    save_file(YoloNet(TINY).state_dict(), str(path))
    path.with_suffix(".json").write_text(json.dumps(meta))
    return path


def test_detector_frame_size_is_the_smallest_trained_on(tmp_path):
    both = _save_tiny(tmp_path / "a.safetensors", [[640, 360], [320, 180]])
    assert YoloDetector(both).frame_size == (320, 180)
    assert YoloDetector(_save_tiny(tmp_path / "b.safetensors")).frame_size == (640, 360)
    det = YoloDetector(both)
    (found,) = det.detect([np.zeros((180, 320, 3), np.uint8)])
    assert found.boxes.shape[1] == 4


def test_missing_weights_name_the_file_and_the_command(tmp_path):
    with pytest.raises(FileNotFoundError, match="envcomplex.sim.detectors.train_yolo"):
        load_model(tmp_path / "nope.safetensors")


def test_detector_rejects_bad_frames_and_thresholds():
    if not SHIPPED_WEIGHTS.is_file():
        pytest.skip("no shipped weights")
    with pytest.raises(ValueError, match="conf_threshold"):
        YoloDetector(conf_threshold=2.0)
    det = YoloDetector()
    with pytest.raises(ValueError, match="frame 0"):
        det.detect([np.zeros((360, 640), np.uint8)])
    assert det.detect([]) == []


def _held_out_state(seed: int):
    """highway-fast-v0 one step after reset with a seed no training run used; skips the test
    without shipped weights."""
    if not SHIPPED_WEIGHTS.is_file():
        pytest.skip("no shipped weights")
    import gymnasium as gym
    import highway_env  # noqa: F401

    env = gym.make("highway-fast-v0")
    env.reset(seed=seed)
    env.step(1)
    return env


def test_shipped_weights_find_the_oracle_cars():
    """On a day frame of a held-out seed, YOLO finds the large cars the oracle sees."""
    from envcomplex.sim import DashcamRenderer
    from envcomplex.sim.detectors.average_precision import box_iou

    env = _held_out_state(123_456)
    frame, truth = DashcamRenderer(condition="day").render_with_objects(env)
    found = YoloDetector().detect([frame])[0]
    big = truth.boxes[(truth.boxes[:, 3] - truth.boxes[:, 1]) >= 15]
    assert len(big) > 0
    iou = box_iou(big, found.boxes)
    assert (iou.max(1) >= 0.5).mean() >= 0.8
    assert found.boxes[:, 2].max() <= 640 and found.boxes[:, 3].max() <= 360


def test_precision_names_and_auto():
    with pytest.raises(ValueError, match="precision"):
        resolve_precision("float16")
    assert resolve_precision("float32") == torch.float32
    assert resolve_precision("auto") == (torch.bfloat16 if native_bfloat16() else torch.float32)


def test_bfloat16_finds_what_float32_finds():
    from envcomplex.sim import DashcamRenderer
    from envcomplex.sim.detectors.average_precision import box_iou

    env = _held_out_state(123_457)
    frame = DashcamRenderer(320, 180).render(env)
    full = YoloDetector(precision="float32").detect([frame])[0]
    half = YoloDetector(precision="bfloat16")
    assert half.model.heads[0].weight.dtype == torch.bfloat16
    low = half.detect([frame])[0]
    height = full.boxes[:, 3] - full.boxes[:, 1]
    sure = full.scores > 0.5
    assert low.boxes.dtype == np.float32
    for min_height, min_iou in ((8, 0.7), (15, 0.9)):  # a pixel matters more on small ones
        boxes = full.boxes[sure & (height >= min_height)]
        assert len(boxes) > 0
        assert (box_iou(boxes, low.boxes).max(1) >= min_iou).all()


def test_fused_network_gives_the_same_outputs():
    torch.manual_seed(1)
    net = YoloNet(TINY)
    net.train()
    for _ in range(3):  # move the BatchNorm statistics away from their initial values
        net(torch.rand(4, 3, 32, 64) * 2)
    net.eval()
    x = torch.rand(2, 3, 32, 64)
    with torch.no_grad():
        before = [o.clone() for o in net(x)]
        after = net.fuse()(x)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in net.modules())
    for a, b in zip(before, after):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-4)


# the training command, and its name until the detectors moved to envcomplex/sim/detectors/
TRAINING_COMMANDS = (
    "python -m envcomplex.sim.detectors.train_yolo ",
    "python -m envcomplex.sim.train_detector ",
)


def test_shipped_weights_list_the_runs_that_made_them():
    """Every invocation that trained the shipped weights is recorded, in order: a resumed
    run recomputes the learning-rate schedule, so the last command alone does not
    reproduce them."""
    if not SHIPPED_WEIGHTS.is_file():
        pytest.skip("no shipped weights")
    meta = json.loads(SHIPPED_WEIGHTS.with_suffix(".json").read_text())
    runs = meta["runs"]
    assert runs and all(r["command"].startswith(TRAINING_COMMANDS) for r in runs)
    firsts = [r["first_epoch"] for r in runs]
    assert firsts[0] == 1 and firsts == sorted(firsts)
    assert meta["command"] == runs[-1]["command"]
    assert [e["epoch"] for e in meta["log"]] == list(range(1, len(meta["log"]) + 1))
    assert f"--epochs {len(meta['log'])}" in runs[-1]["command"]
    if meta.get("init"):  # fine-tuned: the runs that made the starting weights, too
        assert "--init " in meta["command"]
        init_runs = meta["init"]["runs"]
        assert init_runs and all(r["command"].startswith(TRAINING_COMMANDS) for r in init_runs)
        assert [r["first_epoch"] for r in init_runs][0] == 1


def _horizon_centre(geometry, w0, h0):
    scale, ox, oy = geometry
    return np.array([w0 / 2 * scale + ox, h0 / 2 * scale + oy])


@pytest.mark.parametrize("size", [(640, 360), (1280, 720), (960, 540)])
def test_zoom_window_keeps_the_horizon_centre_at_twice_the_scale(size):
    """The telephoto window puts the horizon's centre on the input point the full pass puts
    it on, at twice its scale, and a box in the frame lands where its geometry says."""
    cfg = YoloConfig()
    w0, h0 = size
    frame = np.zeros((h0, w0, 3), np.uint8)
    box = np.array([w0 * 0.45, h0 * 0.47, w0 * 0.55, h0 * 0.56])  # near the horizon's centre
    x1, y1, x2, y2 = box.astype(int)
    frame[y1:y2, x1:x2] = 255
    _, *full = letterbox(frame, cfg.input_width, cfg.input_height, cfg.crop_top)
    window, *zoom = zoom_window(frame, cfg.input_width, cfg.input_height, full, 2.0)
    assert window.shape == (cfg.input_height, cfg.input_width, 3)
    assert zoom[0] == pytest.approx(2 * full[0], rel=0.01)
    np.testing.assert_allclose(
        _horizon_centre(zoom, w0, h0), _horizon_centre(full, w0, h0), atol=1.0
    )
    ys, xs = np.nonzero(window[..., 0] > 127)
    expected = np.array([x1, y1, x2, y2]) * zoom[0] + np.array([zoom[1], zoom[2]] * 2)
    np.testing.assert_allclose([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], expected, atol=1.5)


def test_zoom_window_at_640x360_is_a_slice_and_none_without_spare_pixels():
    cfg = YoloConfig()
    frame = np.random.default_rng(0).integers(0, 255, (360, 640, 3), dtype=np.uint8)

    def window(f):
        _, *geometry = letterbox(f, 320, 128, cfg.crop_top)
        return zoom_window(f, 320, 128, geometry, 2.0)

    image, scale, ox, oy = window(frame)
    assert (scale, ox, oy) == (1.0, -160.0, -142.0)
    np.testing.assert_array_equal(image, frame[142:270, 160:480])
    assert window(frame[::2, ::2]) is None  # would upsample
    assert window(frame[:, :200]) is None  # reaches outside


def test_zoom_must_magnify():
    with pytest.raises(ValueError, match="zoom"):
        YoloDetector(zoom=1.0)
    with pytest.raises(ValueError, match="max_boxes"):
        YoloDetector(max_boxes=0)


def test_zoom_pass_adds_to_the_first_and_skips_small_frames():
    """At 640x360 the detector keeps what one pass finds and may add far objects; at
    320x180 (no pixels to spare) it is exactly one pass."""
    from envcomplex.sim import DashcamRenderer
    from envcomplex.sim.detectors.average_precision import box_iou

    env = _held_out_state(123_458)
    small = DashcamRenderer(320, 180).render(env)
    two, one = YoloDetector(precision="float32"), YoloDetector(precision="float32", zoom=None)
    a, b = two.detect([small])[0], one.detect([small])[0]
    np.testing.assert_array_equal(a.boxes, b.boxes)
    assert a.categories == b.categories
    frame = DashcamRenderer(640, 360).render(env)
    halved = np.ascontiguousarray(frame[::2, ::2])
    (zoomed, single), (alone, half) = two.detect([frame, halved]), one.detect([frame, halved])
    sure = alone.boxes[alone.scores > 0.5]
    assert len(sure) > 0
    assert (box_iou(sure, zoomed.boxes).max(1) >= 0.7).all()  # the sharper of two may stay
    assert len(zoomed) >= len(sure)
    np.testing.assert_allclose(single.boxes, half.boxes, atol=1e-3)  # a batch mixes sizes
