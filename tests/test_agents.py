"""Tests of the agents package: config, extractor, variants, factory and evaluation."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import pytest
import torch
from stable_baselines3 import DQN, PPO

from agents import (
    AgentConfig,
    DictFlattenExtractor,
    VariantObservation,
    eval_seeds,
    evaluate,
    make_agent,
    make_variant_env,
)


class FakeComplexityEnv(gym.Env):
    """A Dict env shaped like ComplexityHighway-v0: kinematics, complexity, true level."""

    observation_space = gym.spaces.Dict(
        {
            "kinematics": gym.spaces.Box(-1, 1, (3, 2), np.float32),
            "complexity": gym.spaces.Box(0, 1, (5,), np.float32),
        }
    )
    action_space = gym.spaces.Discrete(2)

    def _obs(self):
        probs = np.array([0.1, 0.2, 0.4, 0.2, 0.1], np.float32)
        return {"kinematics": np.zeros((3, 2), np.float32), "complexity": probs}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {"complexity_true": 3}

    def step(self, action):
        self.t += 1
        return self._obs(), 1.0, self.t >= 3, False, {"complexity_true": self.t % 5}


def test_dqn_defaults_follow_highway_envs_example() -> None:
    c = AgentConfig.for_algo("dqn")
    assert c.net_arch == (256, 256) and c.learning_rate == 5e-4 and c.buffer_size == 15_000
    assert (c.learning_starts, c.batch_size, c.gamma, c.target_update_interval) == (
        200,
        32,
        0.8,
        50,
    )


def test_config_rejects_unknown_keys_and_bad_values() -> None:
    with pytest.raises(TypeError, match="unknown AgentConfig field.*buffer"):
        AgentConfig.for_algo("dqn", buffer=3)
    with pytest.raises(ValueError, match="algo"):
        AgentConfig(algo="sac")
    with pytest.raises(ValueError, match="gamma"):
        AgentConfig(gamma=1.5)
    with pytest.raises(ValueError, match="select_every must be >= 0.*-1"):
        AgentConfig(select_every=-1)


def test_selection_settings_are_in_the_dict_only_when_on() -> None:
    assert "select_every" not in AgentConfig().to_dict()  # runs saved before keep their keys
    on = AgentConfig(select_every=2000).to_dict()
    assert (on["select_every"], on["select_episodes"]) == (2000, 20)
    assert AgentConfig(**{**on, "net_arch": (256, 256)}) == AgentConfig(select_every=2000)


def test_extractor_concatenates_in_key_order() -> None:
    space = FakeComplexityEnv.observation_space
    ext = DictFlattenExtractor(space)
    assert ext.features_dim == 3 * 2 + 5
    obs = {"kinematics": torch.ones(4, 3, 2), "complexity": torch.zeros(4, 5)}
    out = ext(obs)
    assert out.shape == (4, 11)
    assert out[:, :5].sum() == 0 and out[:, 5:].sum() == 4 * 6  # complexity sorts first
    with pytest.raises(TypeError, match="Dict observation space"):
        DictFlattenExtractor(gym.spaces.Box(0, 1, (3,)))


def test_extractor_sizes_its_features_from_the_space_without_sampling(monkeypatch) -> None:
    def no_sample(*_args, **_kwargs):
        raise AssertionError("the features' size must come from the shapes, not a sample")

    monkeypatch.setattr(gym.spaces.Box, "sample", no_sample)
    space = gym.spaces.Dict(
        {"kinematics": gym.spaces.Box(-1, 1, (7, 4)), "complexity": gym.spaces.Box(0, 1, (5,))}
    )
    assert DictFlattenExtractor(space).features_dim == 7 * 4 + 5
    with pytest.raises(TypeError, match="observation 'k' must be a Box"):
        DictFlattenExtractor(gym.spaces.Dict({"k": gym.spaces.Discrete(3)}))


@pytest.mark.parametrize("variant", ["baseline", "noise"])
def test_plain_highway_variants(variant: str) -> None:
    env = make_variant_env("highway-fast-v0", variant, seed=0)
    keys = {"kinematics"} | ({"complexity"} if variant == "noise" else set())
    assert set(env.observation_space.spaces) == keys
    obs, _ = env.reset(seed=42)
    for _ in range(3):
        assert obs in env.observation_space
        if variant == "noise":
            assert obs["complexity"].sum() == pytest.approx(1.0, abs=1e-5)
        obs, *_ = env.step(1)


@pytest.mark.parametrize("variant", ["complexity", "oracle"])
def test_complexity_variants_need_a_complexity_env(variant: str) -> None:
    with pytest.raises(ValueError, match="needs an environment that predicts complexity"):
        make_variant_env("highway-fast-v0", variant)


def test_variants_on_a_complexity_env() -> None:
    obs, _ = VariantObservation(FakeComplexityEnv(), "complexity").reset()
    np.testing.assert_allclose(obs["complexity"], [0.1, 0.2, 0.4, 0.2, 0.1])
    oracle = VariantObservation(FakeComplexityEnv(), "oracle")
    obs, _ = oracle.reset()
    assert obs["complexity"].tolist() == [0, 0, 0, 1, 0]
    obs, *_ = oracle.step(0)
    assert obs["complexity"].tolist() == [0, 1, 0, 0, 0]
    assert set(VariantObservation(FakeComplexityEnv(), "baseline").reset()[0]) == {"kinematics"}
    a = VariantObservation(FakeComplexityEnv(), "noise", seed=5).reset()[0]["complexity"]
    b = VariantObservation(FakeComplexityEnv(), "noise", seed=5).reset()[0]["complexity"]
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="variant must be one of"):
        VariantObservation(FakeComplexityEnv(), "random")


@pytest.mark.parametrize(("algo", "cls"), [("dqn", DQN), ("ppo", PPO)])
def test_make_agent_learns_and_uses_the_same_net(algo: str, cls: type) -> None:
    env = make_variant_env("highway-fast-v0", "noise", seed=0)
    model = make_agent(env, AgentConfig.for_algo(algo, n_steps=64, batch_size=32), seed=0)
    assert isinstance(model, cls)
    extractors = [m for m in model.policy.modules() if isinstance(m, DictFlattenExtractor)]
    assert extractors and extractors[0].features_dim == 5 * 5 + 5
    linears = [m for m in model.policy.modules() if isinstance(m, torch.nn.Linear)]
    assert linears[0].in_features == 5 * 5 + 5 and linears[0].out_features == 256
    model.learn(64)
    assert model.num_timesteps >= 64


def test_evaluation_uses_fixed_seeds_and_is_deterministic() -> None:
    env = make_variant_env("highway-fast-v0", "baseline", seed=0)
    model = make_agent(env, AgentConfig.for_algo("dqn"), seed=1)
    seeds = eval_seeds(2)
    assert seeds == eval_seeds(2) and min(seeds) >= 1_000_000
    first = evaluate(model, make_variant_env("highway-fast-v0", "baseline"), seeds)
    second = evaluate(model, make_variant_env("highway-fast-v0", "baseline"), seeds)
    assert [r.scenario_seed for r in first] == seeds
    assert [r.episode_return for r in first] == [r.episode_return for r in second]
    for r in first:
        assert r.length >= 1 and r.distance > 0 and 15 < r.mean_speed < 45
        assert np.isnan(r.mean_complexity_predicted) and np.isnan(r.mean_complexity_true)


def test_agent_overrides_are_typed_and_bad_ones_named() -> None:
    from agents import AgentConfig

    got = AgentConfig.parse_overrides(["gamma=0.95", "net_arch=128,64", "buffer_size=50000"])
    assert got == {"gamma": 0.95, "net_arch": (128, 64), "buffer_size": 50_000}
    assert AgentConfig.for_algo("dqn", **got).net_arch == (128, 64)
    with pytest.raises(ValueError, match="buffer_size must be int, got '1e4'"):
        AgentConfig.parse_overrides(["buffer_size=1e4"])
    with pytest.raises(ValueError, match="unknown agent setting 'algo'"):
        AgentConfig.parse_overrides(["algo=ppo"])


@pytest.mark.parametrize(
    ("dx", "lane_offset", "kind"),
    [(8.0, 0, "rear-end"), (-8.0, 0, "struck from behind"), (1.0, 1, "side")],
)
def test_crash_kind_reads_where_the_other_vehicle_was(dx, lane_offset, kind) -> None:
    from highway_env.vehicle.kinematics import Vehicle

    from agents import crash_kind

    env = gym.make("highway-fast-v0", config={"lanes_count": 3, "vehicles_count": 0})
    env.reset(seed=0)
    road, ego = env.unwrapped.road, env.unwrapped.vehicle
    lane = road.network.get_lane(ego.lane_index)
    s, _ = lane.local_coordinates(ego.position)
    index = (ego.lane_index[0], ego.lane_index[1], (ego.lane_index[2] + lane_offset) % 3)
    other = Vehicle(road, road.network.get_lane(index).position(s + dx, 0), speed=20)
    road.vehicles.append(other)
    ego.crashed = other.crashed = True
    assert crash_kind(env) == kind
    other.crashed = False
    assert crash_kind(env) == "other"  # nothing crashed near: the road's edge or an object
