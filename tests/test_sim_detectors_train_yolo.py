"""train_yolo end to end on a tiny run: frames cached, weights and report written, resumable."""

from __future__ import annotations

import json

import numpy as np
import pytest

from envcomplex.detection.base import Detection
from envcomplex.sim.detectors import train_yolo
from envcomplex.sim.detectors.yolo import YoloConfig, YoloDetector


def test_tiny_run_writes_weights_report_and_resumes(tmp_path, capsys):
    argv = [
        "--out",
        str(tmp_path),
        "--train-episodes",
        "2",
        "--val-episodes",
        "1",
        "--frames-per-episode",
        "2",
        "--epochs",
        "1",
        "--batch",
        "2",
    ]
    meta = train_yolo.main(argv)
    assert (tmp_path / "yolo-sim.safetensors").is_file()
    saved = json.loads((tmp_path / "yolo-sim.json").read_text())
    assert saved["command"] == "python -m envcomplex.sim.detectors.train_yolo " + " ".join(argv)
    assert saved["seed"] == 0 and saved["val_seeds"][0] == train_yolo.VAL_SEED_START
    assert YoloConfig.from_dict(saved["config"]) == YoloConfig()
    assert {"map50_all", "map50_all_all_sizes"} <= set(saved["evaluation"])
    (cache,) = (tmp_path / "cache").glob("train-*.npz")
    assert 1 <= meta["train_frames"] == len(np.load(cache)["images"]) <= 4
    det = YoloDetector(tmp_path / "yolo-sim.safetensors")
    assert len(det.detect([np.zeros((360, 640, 3), np.uint8)])) == 1
    assert saved["frame_sizes"] == [[640, 360]] and det.frame_size == (640, 360)
    assert saved["init"] is None
    capsys.readouterr()
    again = [*argv[:-4], "--epochs", "2", "--batch", "2"]
    train_yolo.main(again)  # one more epoch
    assert "resuming" in capsys.readouterr().out
    saved = json.loads((tmp_path / "yolo-sim.json").read_text())
    assert [e["epoch"] for e in saved["log"]] == [1, 2]
    prefix = "python -m envcomplex.sim.detectors.train_yolo "
    assert saved["runs"] == [
        {"command": prefix + " ".join(argv), "first_epoch": 1},
        {"command": prefix + " ".join(again), "first_epoch": 2},
    ]


def test_cached_frames_are_reused(tmp_path):
    cfg = YoloConfig()
    a = train_yolo.make_frames(range(3, 4), 2, cfg, tmp_path, "t")
    files = list(tmp_path.glob("t-*.npz"))
    assert len(files) == 1
    b = train_yolo.make_frames(range(3, 4), 2, cfg, tmp_path, "t")
    np.testing.assert_array_equal(a.images, b.images)
    assert a.images.shape[1:] == (128, 320, 3) and len(a.boxes) == len(a.images)
    assert sum(map(len, a.boxes)) > 0
    for boxes in a.boxes:  # oracle boxes in the input's pixels, below the cropped sky
        assert (boxes >= 0).all() and (boxes[:, [0, 2]] <= 320).all()
        assert (boxes[:, 3] <= 128).all() and (boxes[:, 3] > 38).all()  # under the horizon (row 38)


def test_obstacles_are_kept_ahead_as_the_ego_passes_them():
    import gymnasium as gym
    import highway_env  # noqa: F401
    from highway_env.vehicle.objects import Obstacle

    env = gym.make("highway-fast-v0", config={"vehicles_count": 0})
    env.reset(seed=0)
    base = env.unwrapped
    rng = np.random.default_rng(0)
    train_yolo._place_obstacles(base, rng, 3)
    ego = base.vehicle

    def ahead() -> list[float]:
        return [o.position[0] - ego.position[0] for o in base.road.objects]

    assert all(isinstance(o, Obstacle) for o in base.road.objects)
    assert len(ahead()) == 3 and all(25.0 <= d <= 160.0 + 1 for d in ahead())
    base.road.objects[0].position = ego.position - np.array([30.0, 0.0])  # passed
    assert train_yolo._drop_passed(base) == 2 and min(ahead()) > -10.0
    train_yolo._place_obstacles(base, rng, 3 - 2)  # what _episode does every step
    assert len(ahead()) == 3


def test_obstacle_settings_change_the_episodes_and_their_cache(tmp_path):
    cfg = YoloConfig()
    obstacle = cfg.classes.index("obstacle")
    none = train_yolo.make_frames(range(0, 1), 3, cfg, tmp_path, "t", obstacles=(0.0, 0, 0))
    many = train_yolo.make_frames(range(0, 1), 3, cfg, tmp_path, "t", obstacles=(1.0, 6, 6))
    assert train_yolo.ENV_IDS[0].startswith("highway")  # seed 0 drives the highway
    assert len(list(tmp_path.glob("t-*.npz"))) == 2  # cached apart
    assert not any((c == obstacle).any() for c in none.classes)
    assert any((c == obstacle).any() for c in many.classes)
    with pytest.raises(ValueError, match="obstacles must be"):
        train_yolo.make_frames(range(0, 1), 3, cfg, tmp_path, "t", obstacles=(0.5, 3, 2))


def test_frames_can_be_drawn_at_another_size(tmp_path):
    cfg = YoloConfig()
    small = train_yolo.make_frames(range(3, 4), 2, cfg, tmp_path, "t", frame_sizes=[(320, 180)])
    big = train_yolo.make_frames(range(3, 4), 2, cfg, tmp_path, "t")
    assert len(list(tmp_path.glob("t-*.npz"))) == 2  # cached apart
    assert small.images.shape == big.images.shape  # both letterboxed to the input
    for a, b in zip(small.boxes, big.boxes):  # the same objects, drawn at another scale
        np.testing.assert_allclose(a, b, atol=1.5)
    exact = train_yolo.make_frames(
        range(3, 4), 2, cfg, tmp_path, "t", frame_sizes=[(320, 180)], label_size=(640, 360)
    )
    np.testing.assert_array_equal(exact.images, small.images)
    for a, b in zip(exact.boxes, big.boxes):  # labelled in the 640x360 frame: its boxes
        np.testing.assert_array_equal(a, b)


def test_frame_sizes_take_turns_over_each_env_id():
    sizes = [(640, 360), (320, 180)]
    n = len(train_yolo.ENV_IDS)
    pairs = {
        (train_yolo.ENV_IDS[seed % n], train_yolo.episode_frame_size(seed, sizes))
        for seed in range(2 * n)
    }
    assert pairs == {(env, size) for env in train_yolo.ENV_IDS for size in sizes}


def test_init_copies_weights_of_the_same_network_only(tmp_path):
    import torch
    from safetensors.torch import save_file

    from envcomplex.sim.detectors.yolo import YoloNet

    tiny = YoloConfig(input_width=64, input_height=32, widths=(4, 8, 8, 16, 16))
    path = tmp_path / "init.safetensors"
    torch.manual_seed(3)
    save_file(YoloNet(tiny).state_dict(), str(path))
    runs = [{"command": "python -m envcomplex.sim.detectors.train_yolo --out x", "first_epoch": 1}]
    path.with_suffix(".json").write_text(json.dumps({"config": tiny.to_dict(), "runs": runs}))
    other_input = YoloNet(YoloConfig(input_width=96, input_height=64, widths=tiny.widths))
    assert train_yolo._load_init(other_input, path) == runs
    for k, v in YoloNet(tiny).state_dict().items():
        assert other_input.state_dict()[k].shape == v.shape
    torch.testing.assert_close(other_input.stages[0][0][0].weight, _weights(path))
    with pytest.raises(ValueError, match="widths"):
        train_yolo._load_init(YoloNet(YoloConfig()), path)
    earlier = [
        {"command": "python -m envcomplex.sim.detectors.train_yolo --out y", "first_epoch": 1}
    ]
    meta = {"config": tiny.to_dict(), "runs": runs, "init": {"weights": "w", "runs": earlier}}
    path.with_suffix(".json").write_text(json.dumps(meta))  # fine-tuned weights: whole chain
    assert train_yolo._load_init(other_input, path) == earlier + runs


def _weights(path):
    from safetensors.torch import load_file

    return load_file(str(path))["stages.0.0.0.weight"]


def test_evaluate_detectors_scores_each_detector_on_the_same_frames():
    from envcomplex.sim.detectors.yolo import SHIPPED_WEIGHTS, YoloDetector

    if not SHIPPED_WEIGHTS.is_file():
        pytest.skip("no shipped weights")

    class Blind:
        def detect(self, frames):
            return [Detection(np.zeros((0, 4)), []) for _ in frames]

    seeds = range(200_000, 200_003)
    yolo = YoloDetector(precision="float32", **train_yolo.EVAL_THRESHOLDS)
    result = train_yolo.evaluate_detectors({"yolo": yolo, "blind": Blind()}, seeds)
    assert result["yolo"]["frames_all"] == result["blind"]["frames_all"] > 10
    assert result["yolo"]["boxes_all"] == result["blind"]["boxes_all"] > 0
    assert result["blind"]["map50_all"] == 0.0
    assert result["yolo"]["map50_all"] > 0.5
    small = train_yolo.evaluate_detectors({"yolo": yolo}, seeds, (320, 180))["yolo"]
    assert small["frames_all"] == result["yolo"]["frames_all"]
