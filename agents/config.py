"""Agent hyper-parameters: one frozen config per algorithm, shared by every variant."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from envcomplex.config import reject_unknown_keys

ALGOS = ("dqn", "ppo")


@dataclass(frozen=True)
class AgentConfig:
    """Hyper-parameters of an SB3 agent; every variant of a comparison gets the same ones.

    The DQN defaults are those of highway-env's stable-baselines3 DQN example
    (``scripts/sb3_highway_dqn.py``): MLP 256-256, lr 5e-4, buffer 15k, learning_starts 200,
    batch 32, gamma 0.8, one gradient step per environment step, target update every 50.
    """

    algo: str = "dqn"
    net_arch: tuple[int, ...] = (256, 256)
    learning_rate: float = 5e-4
    gamma: float = 0.8
    batch_size: int = 32
    # DQN
    buffer_size: int = 15_000
    learning_starts: int = 200
    train_freq: int = 1  # [environment steps]
    gradient_steps: int = 1
    target_update_interval: int = 50  # [environment steps]
    exploration_fraction: float = 0.1  # SB3's default, as in the example
    exploration_final_eps: float = 0.05
    # PPO
    n_steps: int = 256  # [environment steps per update]
    n_epochs: int = 10
    ent_coef: float = 0.0
    # keep the best policy on validation scenarios (agents.selection); 0: keep the last
    select_every: int = 0  # [environment steps]
    select_episodes: int = 20  # validation scenarios each time

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, got {self.algo!r}")
        if not self.net_arch or any(int(h) <= 0 for h in self.net_arch):
            raise ValueError(f"net_arch must be positive layer sizes, got {self.net_arch}")
        if not 0 < self.gamma <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")
        if self.learning_rate <= 0 or self.batch_size <= 0:
            raise ValueError("learning_rate and batch_size must be positive")
        if self.select_every < 0 or self.select_episodes < 1:
            raise ValueError(
                "select_every must be >= 0 and select_episodes >= 1, got "
                f"{self.select_every}, {self.select_episodes}"
            )

    @classmethod
    def for_algo(cls, algo: str, **overrides: Any) -> AgentConfig:
        """The defaults for ``algo`` with ``overrides``; an unknown key raises, naming it."""
        reject_unknown_keys(cls, overrides, "AgentConfig field")
        base = cls(algo=algo)
        if algo == "ppo":
            base = replace(base, learning_rate=3e-4, batch_size=64, gamma=0.8)
        return replace(base, **overrides)

    @classmethod
    def parse_overrides(cls, items: Sequence[str]) -> dict[str, Any]:
        """``["gamma=0.95", "net_arch=256,256"]`` as typed overrides; a bad item raises
        ``ValueError`` naming it."""
        kinds = {f.name: f.default for f in fields(cls)}
        out: dict[str, Any] = {}
        for item in items:
            key, sep, text = item.partition("=")
            key = key.strip()
            if not sep or not key:
                raise ValueError(f"agent setting {item!r} is not K=V")
            if key not in kinds or key == "algo":
                known = ", ".join(k for k in kinds if k != "algo")
                raise ValueError(f"unknown agent setting {key!r}; known: {known}")
            default = kinds[key]
            try:
                if isinstance(default, tuple):
                    out[key] = tuple(int(v) for v in text.split(","))
                else:
                    out[key] = type(default)(text)
            except ValueError:
                kind = (
                    "comma-separated ints" if isinstance(default, tuple) else type(default).__name__
                )
                raise ValueError(f"agent setting {key} must be {kind}, got {text!r}") from None
        return out

    def to_dict(self) -> dict[str, Any]:
        """The fields as JSON; the selection's only when it is on, so that what identifies a
        run saved before they existed (``compare_agents``' run keys) is unchanged."""
        d = asdict(self)
        d["net_arch"] = list(self.net_arch)
        if not self.select_every:
            del d["select_every"], d["select_episodes"]
        return d


__all__ = ["ALGOS", "AgentConfig"]
