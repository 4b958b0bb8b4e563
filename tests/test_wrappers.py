"""Tests of envcomplex.wrappers.ComplexityObservation and the envs ids."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import envs
from envcomplex.model import ComplexityConfig, ComplexityNet
from envcomplex.seeding import seed_everything
from envcomplex.sim.dashcam import DashcamRenderer
from envcomplex.wrappers import ComplexityObservation


@pytest.fixture(scope="module")
def weights(tmp_path_factory) -> str:
    """A randomly initialised classifier saved like shipped weights."""
    seed_everything(0)
    net = ComplexityNet(ComplexityConfig())
    path = tmp_path_factory.mktemp("weights") / "random.safetensors"
    net.save_pretrained(path)
    return str(path)


def make(weights: str, **kwargs) -> gym.Env:
    return gym.make("ComplexityHighway-v0", classifier=weights, **kwargs)


def test_observation_and_info_every_step(weights) -> None:
    env = make(weights)
    obs, info = env.reset(seed=42)
    for _ in range(4):
        assert obs in env.observation_space
        assert set(obs) == {"kinematics", "complexity"} and obs["kinematics"].shape == (5, 5)
        probs = obs["complexity"]
        assert probs.sum() == pytest.approx(1.0, abs=1e-5)
        c = info["complexity"]
        assert c["level"] == int(np.argmax(probs)) and len(c["probs"]) == 5
        assert c["expected"] == pytest.approx(float(np.dot(probs, np.arange(5))), abs=1e-5)
        assert info["complexity_true"] in range(5)
        obs, _, terminated, truncated, info = env.step(1)
        if terminated or truncated:
            break


def test_level_feature_and_flat_observation(weights) -> None:
    env = make(weights, feature="level", flatten=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.shape == (5 * 5 + 5,) and obs in env.observation_space
    one_hot = obs[-5:]
    assert one_hot.sum() == 1.0 and one_hot[info["complexity"]["level"]] == 1.0


def test_keyframes_follow_a_3_hz_clock_on_5_hz_steps(weights) -> None:
    env = make(weights)
    env.reset(seed=0)
    assert env.get_wrapper_attr("encoder").n_seen == 1  # the reset's keyframe
    env.step(1)
    env.step(1)
    # ticks 0, 1/3, ..., 2 s met at simulation steps 0, 0.4, 0.8, 1.0, 1.4, 1.8, 2.0 s
    assert env.get_wrapper_attr("encoder").n_seen == 7
    env.reset(seed=1)
    assert env.get_wrapper_attr("encoder").n_seen == 1  # reset clears the window


def test_incremental_complexity_equals_the_full_window(weights) -> None:
    base = gym.make("highway-fast-v0")
    wrapper = ComplexityObservation(base, classifier=weights)
    heat: list[np.ndarray] = []
    extend = wrapper.encoder.extend

    def recording(batch: np.ndarray) -> None:  # the keyframes of one policy step, batched
        heat.extend(np.array(batch))
        extend(batch)

    wrapper.encoder.extend = recording
    obs, _ = wrapper.reset(seed=3)
    for _ in range(5):  # 5 s: the 12-keyframe window is full
        obs, _, terminated, truncated, _ = wrapper.step(1)
        assert not (terminated or truncated)
    full = wrapper.model.predict(np.stack(heat[-12:]), wrapper._dynamics_window())
    np.testing.assert_allclose(obs["complexity"], full, atol=1e-5)


def test_oracle_renders_no_pixels(weights, monkeypatch) -> None:
    def no_render(*_args):
        raise AssertionError("the oracle must not render")

    monkeypatch.setattr(DashcamRenderer, "render", no_render)
    env = make(weights, detector="oracle")
    env.reset(seed=0)
    env.step(1)
    assert len(env.get_wrapper_attr("last_detection")) >= 0


def test_same_seed_same_actions_same_everything(weights) -> None:
    def rollout() -> list:
        env = make(weights)
        obs, info = env.reset(seed=11)
        out = [(obs, info["complexity"], info["complexity_true"])]
        for a in (1, 3, 0, 1):
            obs, _, terminated, truncated, info = env.step(a)
            out.append((obs, info["complexity"], info["complexity_true"]))
            if terminated or truncated:
                break
        return out

    for (o1, c1, t1), (o2, c2, t2) in zip(rollout(), rollout()):
        np.testing.assert_array_equal(o1["kinematics"], o2["kinematics"])
        np.testing.assert_array_equal(o1["complexity"], o2["complexity"])
        assert c1 == c2 and t1 == t2


def test_env_checkers_pass(weights) -> None:
    gym_check_env(make(weights), skip_render_check=True)
    sb3_check_env(ComplexityObservation(gym.make("highway-fast-v0"), classifier=weights))


def test_runs_in_subproc_vec_env(weights) -> None:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = SubprocVecEnv([lambda: make(weights)] * 2, start_method="fork")
    try:
        obs = vec.reset()
        assert obs["complexity"].shape == (2, 5) and obs["kinematics"].shape == (2, 5, 5)
        obs, rewards, dones, infos = vec.step(np.array([1, 1]))
        assert "complexity" in infos[0] and rewards.shape == (2,)
    finally:
        vec.close()


def test_ids_registered_and_arguments_checked(weights) -> None:
    assert set(envs.ENV_IDS) == {
        "ComplexityHighway-v0",
        "ComplexityMerge-v0",
        "ComplexityRoundabout-v0",
    }
    with pytest.raises(TypeError, match="unknown argument.*detectr"):
        gym.make("ComplexityHighway-v0", classifier=weights, detectr="oracle")
    with pytest.raises(TypeError, match="vehicle_count"):
        gym.make("ComplexityHighway-v0", classifier=weights, scenario={"vehicle_count": (1, 2)})
    with pytest.raises(ValueError, match="keyframes, but the classifier takes 12"):
        gym.make("ComplexityHighway-v0", classifier=weights, keyframe_hz=2)
    with pytest.raises(ValueError, match="feature must be one of"):
        gym.make("ComplexityHighway-v0", classifier=weights, feature="raw")


@pytest.mark.parametrize("env_id", ["ComplexityMerge-v0", "ComplexityRoundabout-v0"])
def test_merge_and_roundabout(weights, env_id) -> None:
    env = gym.make(env_id, classifier=weights)
    obs, info = env.reset(seed=0)
    obs, *_ = env.step(1)
    assert obs in env.observation_space and info["scenario"]["lanes_count"] is None


def test_envs_prefix_works_without_import(weights) -> None:
    env = gym.make("envs:ComplexityHighway-v0", classifier=weights)
    assert isinstance(env.observation_space, gym.spaces.Dict)


def test_no_classifier_means_no_perception_but_the_rubric(monkeypatch) -> None:
    def no_model(*_args, **_kwargs):
        raise AssertionError("no classifier may be loaded")

    monkeypatch.setattr(ComplexityNet, "from_pretrained", no_model)
    env = gym.make("ComplexityHighway-v0", classifier=None)
    assert set(env.observation_space.spaces) == {"kinematics"}
    obs, info = env.reset(seed=0)
    obs, *_, info = env.step(1)
    assert obs in env.observation_space and "complexity" not in info
    assert info["complexity_true"] in range(5)
    flat = gym.make("ComplexityHighway-v0", classifier=None, flatten=True)
    assert flat.observation_space.shape == (25,)


def test_dynamics_window_uses_the_stores_left_positive_frame(weights) -> None:
    # Regression: highway-env's yaw is positive to the right, BDD's (and the stores') to the
    # left; a lane change to the left must show a positive yaw rate to the classifier.
    base = gym.make("highway-fast-v0", config={"lanes_count": 3, "initial_lane_id": 2})
    wrapper = ComplexityObservation(base, classifier=weights)
    wrapper.reset(seed=0)
    lane_before = wrapper.unwrapped.vehicle.lane_index[2]
    wrapper.step(0)  # LANE_LEFT
    assert wrapper.unwrapped.vehicle.target_lane_index[2] == lane_before - 1
    # The sharpest yaw of a lane change is its first turn, into the new lane.
    yaw = wrapper._dynamics_window()[:, 3]
    assert yaw[np.argmax(np.abs(yaw))] > 0.5
    raw = wrapper.recorder.samples[:, 3]  # the recorder's own frame: to the right
    assert raw[np.argmax(np.abs(raw))] < -0.5


def test_the_rubric_judges_the_oracle_keyframes_whatever_the_perception(weights) -> None:
    """``complexity_true`` is the rubric of the oracle's boxes in the window's keyframes (the
    first repeated until the window is full, as the classifier's), with any detector and
    without a classifier."""
    from envcomplex.sim.detectors.oracle import OracleDetector
    from envcomplex.sim.rubric import keyframe_view, window_score

    runs = {}
    for name, kwargs in {
        "none": {"classifier": None},
        "oracle": {"classifier": weights},
        "yolo": {"classifier": weights, "detector": "yolo"},
        "yolo_4_3": {"classifier": weights, "detector": "yolo", "image_size": (480, 360)},
    }.items():
        env = gym.make("ComplexityHighway-v0", **kwargs)
        _, info = env.reset(seed=5)
        first = keyframe_view(OracleDetector().detect_env(env).boxes, (640, 360))
        assert info["complexity_true_score"] == pytest.approx(window_score([first] * 12, False))
        scores = [info["complexity_true_score"]]
        for _ in range(3):
            *_, info = env.step(1)
            scores.append(info["complexity_true_score"])
        runs[name] = scores
        if name == "yolo":  # drawn at the size the shipped YOLO declares, judged at 640x360
            assert env.get_wrapper_attr("image_size") == (320, 180)
    assert runs["none"] == runs["oracle"] == runs["yolo"] == runs["yolo_4_3"]
    assert len(set(runs["none"])) > 1  # the window moves


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"feature": "raw"}, ValueError, "feature must be one of"),
        ({"keyframe_hz": 0.0}, ValueError, "keyframe_hz and window_s must be > 0"),
        ({"keyframe_hz": 0.1, "window_s": 4.0}, ValueError, "gives no keyframe"),
        ({"keyframe_hz": 2.0}, ValueError, "keyframes, but the classifier takes 12"),
        ({"image_size": (640,)}, ValueError, "image_size must be"),
        ({"torch_threads": 0}, ValueError, "torch_threads must be None or an int >= 1"),
        ({"torch_threads": 2.5}, ValueError, "torch_threads must be None or an int >= 1"),
        ({"env": "flat-dict"}, TypeError, "needs a Box observation"),
    ],
)
def test_bad_arguments_raise_before_torch_threads_change(weights, kwargs, error, match) -> None:
    import torch

    kwargs = dict(kwargs)
    base = gym.make("highway-fast-v0")
    if kwargs.pop("env", None):
        base = gym.wrappers.TransformObservation(
            base, lambda o: {"o": o}, gym.spaces.Dict({"o": base.observation_space})
        )
    before = torch.get_num_threads()
    other = 1 if before != 1 else 2  # a count the call would set, were it accepted
    try:
        torch.set_num_threads(other)
        with pytest.raises(error, match=match):
            ComplexityObservation(base, classifier=weights, **{"torch_threads": 1, **kwargs})
        assert torch.get_num_threads() == other
    finally:
        torch.set_num_threads(before)


def test_accepted_arguments_set_torch_threads(weights) -> None:
    import torch

    before = torch.get_num_threads()
    other = 1 if before != 1 else 2
    try:
        ComplexityObservation(gym.make("highway-fast-v0"), classifier=weights, torch_threads=other)
        assert torch.get_num_threads() == other
        ComplexityObservation(gym.make("highway-fast-v0"), classifier=weights, torch_threads=None)
        assert torch.get_num_threads() == other  # None leaves them
    finally:
        torch.set_num_threads(before)


def test_condition_is_the_scenarios_and_day_without_one(weights) -> None:
    """Explicit cases, not a caught AttributeError: no ScenarioRandomization below the
    wrapper, one that has drawn no scenario yet, and one whose scenarios are all rain."""
    from envcomplex.sim.scenario import ScenarioRandomization, ScenarioRanges

    plain = ComplexityObservation(gym.make("highway-fast-v0"), classifier=weights)
    assert not plain.env.has_wrapper_attr("scenario") and plain.condition == "day"
    rain = ScenarioRanges(condition_probs=(0.0, 0.0, 1.0))
    env = ComplexityObservation(
        ScenarioRandomization(gym.make("highway-fast-v0"), rain), classifier=weights
    )
    assert env.condition == "day"  # no scenario drawn before the first reset
    env.reset(seed=0)
    assert env.condition == "rain"
    yolo = gym.make("ComplexityHighway-v0", classifier=weights, detector="yolo")
    yolo.reset(seed=0)
    wrapper = yolo.get_wrapper_attr("condition")
    assert wrapper == yolo.get_wrapper_attr("scenario").condition
    assert yolo.get_wrapper_attr("_renderer").condition == wrapper  # the dashcam draws it
