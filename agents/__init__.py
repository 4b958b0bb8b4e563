"""Stable-baselines3 agents for the complexity-augmented environments.

``AgentConfig`` holds the hyper-parameters every variant shares, ``make_agent`` builds a DQN
or PPO agent, ``make_variant_env`` shapes what each variant observes, ``evaluate`` plays
fixed held-out scenarios with the deterministic policy, and ``SelectBest`` keeps the best
policy of a run on validation scenarios.
"""

from agents.config import ALGOS, AgentConfig
from agents.episodes import (
    CRASH_KINDS,
    EpisodeResult,
    crash_kind,
    eval_seeds,
    evaluate,
    run_episode,
)
from agents.extractor import DictFlattenExtractor
from agents.factory import make_agent
from agents.selection import VALIDATION_SEED_OFFSET, SelectBest
from agents.variants import VARIANTS, VariantObservation, make_variant_env

__all__ = [
    "ALGOS",
    "CRASH_KINDS",
    "VALIDATION_SEED_OFFSET",
    "VARIANTS",
    "AgentConfig",
    "DictFlattenExtractor",
    "EpisodeResult",
    "SelectBest",
    "VariantObservation",
    "crash_kind",
    "eval_seeds",
    "evaluate",
    "make_agent",
    "make_variant_env",
    "run_episode",
]
