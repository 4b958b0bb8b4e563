"""The complexity dial: episodes that start in traffic of an asked level, as the rubric measures it.

highway-env's knobs (density, vehicle count, lanes) say nothing of how complex the traffic
they give is. :class:`ComplexityDial` asks the rubric. At each reset it draws a scenario,
lets the traffic drive on for one window (:func:`warm_up`: 4 s, 12 keyframes at 3 Hz, the
ego driven meanwhile by highway-env's IDM, the traffic's own driver model), scores that
window with the rubric (:mod:`envcomplex.sim.rubric`) and keeps the episode if its level is
the one asked; else it draws again, up to ``max_tries`` (rejection). The episode then starts
from the warmed-up scene: the agent takes over an ego that has just driven 4 s of traffic of
that level. A try whose ego crashes in the warm-up is never kept.

Where the scenarios are drawn: a :class:`Calibration` (``envcomplex/sim/dial.json``, made by
``python -m envcomplex.sim.dial``) has cut the default scenario ranges into parts (on the
highway: the density range in quarters, times each lane count; merge and roundabout fix their
roads, so one part; and denser traffic than the default ranges give, up to 3.0, where level
4 happens) and counted the levels each part gave. For an asked level the dial draws
a part in proportion to its chance of that level, then a scenario within it, so the scenarios
of the level-k episodes are those in which level k happens by itself (or in denser traffic),
only found sooner.
With other scenario ranges or rubric thresholds than those calibrated, it draws from the
whole ranges (plain rejection). A level that the calibration never saw in an env is refused
when the env is made, with the levels it did see: docs/env.md ("The complexity dial") gives
each env's reachable levels, hit rates and seconds per reset.

``info["dial"]`` (at reset): ``target`` (the level drawn for this episode, uniformly among the
asked ones), ``level`` and ``score`` (the rubric's of the warm-up window), ``hit``
(``level == target``), ``tries`` and ``seed`` (the kept try's reset seed).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np

from envcomplex.sim.hooks import fire_reset, step_unhooked
from envcomplex.sim.rubric import DEFAULT_THRESHOLDS, RubricWindow, score_to_level
from envcomplex.sim.scenario import ScenarioRandomization, ScenarioRanges

N_LEVELS = 5
WARM_UP_S = 4.0  # one classified window
KEYFRAME_HZ = 3.0
IMAGE_SIZE = (640, 360)  # the rubric's frame (the dataset's)
DEFAULT_MAX_TRIES = 40
DENSITY_PARTS = 4
# denser than the default ranges reach (2.0): within them level 4 is about 1 window in 200
DENSER_EDGES = (2.5, 3.0)
CALIBRATION_PATH = Path(__file__).with_name("dial.json")
_SALT = 0xD1A1  # keeps the dial's stream apart from the scenario's and the env's
_PSEUDO = 0.1  # pseudo-count per level: a part never seen to give a level keeps a small chance


class WarmUp(NamedTuple):
    """What :func:`warm_up` measured: the rubric's level and score of the window, and
    whether the ego crashed in it."""

    level: int
    score: float
    crashed: bool


def warm_up(
    env: gym.Env,
    seconds: float = WARM_UP_S,
    keyframe_hz: float = KEYFRAME_HZ,
    thresholds: Sequence[float] = DEFAULT_THRESHOLDS,
    oracle: Any = None,
) -> WarmUp:
    """Drive ``env``'s scene on for ``seconds`` with the ego under highway-env's IDM and
    score the last window of keyframes with the rubric; the ego is handed back to its own
    controller where the IDM left it. No simulation-step hook fires (the warm-up is no part
    of the episode), the env's clock and step count stay at 0. ``oracle``: an
    :class:`~envcomplex.sim.detectors.oracle.OracleDetector` at 640x360 to reuse (making one
    costs more than a tenth of a try)."""
    from envcomplex.sim.detectors.oracle import OracleDetector
    from envcomplex.sim.drive import make_idm_ego

    base = env.unwrapped
    ego = base.vehicle
    driver = make_idm_ego(env)
    oracle = oracle or OracleDetector(*IMAGE_SIZE)
    window = RubricWindow(int(round(WARM_UP_S * keyframe_hz)), IMAGE_SIZE)
    snapshots = [oracle.snapshot(base)]
    dt = 1.0 / float(base.config["simulation_frequency"])
    t, next_keyframe = 0.0, 1.0 / keyframe_hz
    try:
        for _ in range(int(round(seconds / dt))):
            step_unhooked(base, dt)
            t += dt
            while t >= next_keyframe - 1e-9:
                snapshots.append(oracle.snapshot(base))
                next_keyframe += 1.0 / keyframe_hz
            if driver.crashed:
                break
    finally:
        _swap(base, driver, ego)
        _take_state(ego, driver)
    window.extend(d.boxes for d in oracle.detect_snapshots(snapshots))
    score = window.score(crashed=False)
    return WarmUp(score_to_level(score, thresholds), score, bool(driver.crashed))


def _swap(base: Any, old: Any, new: Any) -> None:
    """Put ``new`` back where ``old`` is, on the road and as the controlled vehicle."""
    vehicles = base.road.vehicles
    vehicles[next(k for k, v in enumerate(vehicles) if v is old)] = new
    base.controlled_vehicles[0] = new


def _take_state(ego: Any, driver: Any) -> None:
    """The ego takes the driver's place, lane, route and speed; its target speed becomes the
    fastest of its own not above that speed (a DiscreteMetaAction ego keeps its target
    speeds; none lower: its lowest), so the handover itself speeds nobody into traffic."""
    ego.position, ego.heading, ego.speed = driver.position.copy(), driver.heading, driver.speed
    ego.lane_index, ego.lane = driver.lane_index, driver.lane
    ego.target_lane_index, ego.route = driver.target_lane_index, driver.route
    ego.action = dict(driver.action)
    if hasattr(ego, "target_speeds"):  # MDPVehicle: the fastest not above the speed
        slower = [k for k, v in enumerate(ego.target_speeds) if v <= driver.speed + 1e-6]
        ego.speed_index = max(slower, default=0)
        ego.target_speed = ego.index_to_speed(ego.speed_index)
    else:
        ego.target_speed = driver.target_speed


# -- the calibration ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Part:
    """A part of the scenario ranges and the levels its calibration tries gave."""

    density: tuple[float, float] | None  # None: the env fixes its road and traffic
    lanes: int | None
    levels: tuple[int, ...]  # tries that did not crash, per level 0..4
    crashed: int

    def ranges(self, whole: ScenarioRanges) -> ScenarioRanges:
        if self.density is None:
            return whole
        return replace(whole, vehicles_density=self.density, lanes_count=(self.lanes,))


def parts_of(ranges: ScenarioRanges, highway: bool) -> list[Part]:
    """The parts of ``ranges`` the calibration counts in (no levels yet)."""
    if not highway:
        return [Part(None, None, (0,) * N_LEVELS, 0)]
    lo, hi = ranges.vehicles_density
    cuts = [*np.linspace(lo, hi, DENSITY_PARTS + 1), *(e for e in DENSER_EDGES if e > hi)]
    return [
        Part((float(a), float(b)), int(lanes), (0,) * N_LEVELS, 0)
        for a, b in zip(cuts[:-1], cuts[1:])
        for lanes in ranges.lanes_count
    ]


@dataclass(frozen=True)
class Calibration:
    """The levels each part of an env's scenario ranges gave (see the module docstring)."""

    env_id: str  # highway-env's id
    parts: tuple[Part, ...]
    ranges: ScenarioRanges
    thresholds: tuple[float, ...]

    @property
    def levels(self) -> np.ndarray:
        return np.sum([p.levels for p in self.parts], axis=0)

    def applies_to(self, ranges: ScenarioRanges, thresholds: Sequence[float]) -> bool:
        """Whether these are the ranges (the camera conditions aside: the rubric does not see
        them) and thresholds it was made with."""
        same = replace(ranges, condition_probs=self.ranges.condition_probs) == self.ranges
        return same and tuple(float(t) for t in thresholds) == self.thresholds

    def weights(self, level: int) -> np.ndarray:
        """The chance of drawing each part for ``level``: its smoothed share of that level."""
        counts = np.array([p.levels for p in self.parts], dtype=float) + _PSEUDO
        chance = counts[:, level] / counts.sum(axis=1)
        return chance / chance.sum()

    def hit_rate(self, level: int) -> float:
        """The expected share of tries that reach ``level`` when drawn by :meth:`weights`."""
        counts = np.array([p.levels for p in self.parts], dtype=float)
        tries = counts.sum(axis=1) + np.array([p.crashed for p in self.parts])
        chance = np.divide(counts[:, level], tries, out=np.zeros(len(tries)), where=tries > 0)
        return float(self.weights(level) @ chance)

    def to_dict(self) -> dict[str, Any]:
        return {
            "env_id": self.env_id,
            "ranges": asdict(self.ranges),
            "thresholds": list(self.thresholds),
            "parts": [asdict(p) for p in self.parts],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Calibration:
        parts = tuple(
            Part(
                None if p["density"] is None else tuple(p["density"]),
                p["lanes"],
                tuple(p["levels"]),
                p["crashed"],
            )
            for p in d["parts"]
        )
        ranges = ScenarioRanges.from_dict(d["ranges"])
        return cls(d["env_id"], parts, ranges, tuple(float(t) for t in d["thresholds"]))


def load_calibrations(path: Path = CALIBRATION_PATH) -> dict[str, Calibration]:
    """The calibrations in ``path``, by highway-env id ({} where the file is missing)."""
    if not path.is_file():
        return {}
    data = json.loads(path.read_text())
    return {c["env_id"]: Calibration.from_dict(c) for c in data["calibrations"]}


def calibrate(env_id: str, tries: int, seed: int = 0, progress: Any = None) -> Calibration:
    """Count the warm-up levels of about ``tries`` seeded tries, as many in each part of the
    default scenario ranges of ``env_id``."""
    import highway_env  # noqa: F401  (registers the ids)

    from envcomplex.sim.scenario import _is_highway

    env = ScenarioRandomization(gym.make(env_id))
    whole = ScenarioRanges()
    from envcomplex.sim.detectors.oracle import OracleDetector

    oracle = OracleDetector(*IMAGE_SIZE)
    parts = parts_of(whole, _is_highway(env))
    tries_per_part = math.ceil(tries / len(parts))
    seeds = np.random.SeedSequence([seed, _SALT]).generate_state(len(parts) * tries_per_part)
    for k, part in enumerate(parts):
        levels, crashed = [0] * N_LEVELS, 0
        for j in range(tries_per_part):
            try_seed = int(seeds[k * tries_per_part + j] % (2**31 - 1))
            env.reset(seed=try_seed, options={"ranges": part.ranges(whole)})
            result = warm_up(env, oracle=oracle)
            if result.crashed:
                crashed += 1
            else:
                levels[result.level] += 1
            if progress is not None:
                progress.update(1)
        parts[k] = replace(part, levels=tuple(levels), crashed=crashed)
    env.close()
    return Calibration(env_id, tuple(parts), whole, tuple(DEFAULT_THRESHOLDS))


# -- the wrapper ------------------------------------------------------------------------------


class ComplexityDial(gym.Wrapper):
    """Start each episode in traffic of a level drawn from ``levels`` (see the module docstring).

    Args:
        env: a highway-env env wrapped by :class:`ScenarioRandomization` (the dial draws the
            scenario of each try through it).
        levels: the levels to start in, each in 0..4; each episode draws one uniformly.
        thresholds: the rubric's level thresholds (those of ``info["complexity_true"]``).
        max_tries: tries per reset before the dial keeps its nearest miss.
        calibration: where to draw scenarios; None: the shipped one of the env, where it
            applies to the env's ranges and ``thresholds``.

    Raises:
        ValueError: a level outside 0..4, none, or one the calibration never saw (naming the
            env and the levels it saw).

    Example:
        >>> import highway_env  # noqa: F401
        >>> env = ComplexityDial(ScenarioRandomization(gym.make("highway-fast-v0")), (3,))
        >>> _, info = env.reset(seed=0)
        >>> info["dial"]["target"], info["dial"]["level"], info["dial"]["hit"]
        (3, 3, True)
    """

    def __init__(
        self,
        env: gym.Env,
        levels: Sequence[int],
        thresholds: Sequence[float] = DEFAULT_THRESHOLDS,
        max_tries: int = DEFAULT_MAX_TRIES,
        calibration: Calibration | None = None,
    ) -> None:
        self.levels = check_levels(levels)
        if isinstance(max_tries, bool) or not isinstance(max_tries, int) or max_tries < 1:
            raise ValueError(f"max_tries must be an int >= 1, got {max_tries!r}")
        if not env.has_wrapper_attr("ranges"):
            raise TypeError("ComplexityDial needs an env wrapped by ScenarioRandomization")
        super().__init__(env)
        self.thresholds, self.max_tries = tuple(float(t) for t in thresholds), max_tries
        self.env_id = env.unwrapped.spec.id if env.unwrapped.spec else type(env.unwrapped).__name__
        whole: ScenarioRanges = env.get_wrapper_attr("ranges")
        if calibration is None:
            calibration = load_calibrations().get(self.env_id)
        if calibration is not None and not calibration.applies_to(whole, self.thresholds):
            calibration = None
        self.calibration = calibration
        if calibration is None:  # the whole ranges, plain rejection
            self._ranges = [whole]
            self._weights = {k: np.ones(1) for k in self.levels}
        else:
            _check_reachable(calibration, self.levels)
            self._ranges = [p.ranges(whole) for p in calibration.parts]
            self._weights = {k: calibration.weights(k) for k in self.levels}
        self._rng = np.random.default_rng(_SALT)
        self._oracle: Any = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng([seed, _SALT])
        target = int(self._rng.choice(self.levels))
        nearest: tuple[float, int, int] | None = None  # (miss, part, seed) of the best try
        for tries in range(1, self.max_tries + 1):
            part = int(self._rng.choice(len(self._ranges), p=self._weights[target]))
            try_seed = int(self._rng.integers(2**31 - 1))
            info, result = self._try(part, try_seed, options)
            if result.crashed:
                continue
            if result.level == target:
                return self._start(info, result, target, tries, try_seed)
            miss = abs(result.level - target) + _band_distance(
                result.score, target, self.thresholds
            )
            if nearest is None or miss < nearest[0]:
                nearest = (miss, part, try_seed)
        if nearest is not None:  # the nearest miss again (a seeded reset repeats it exactly)
            info, result = self._try(nearest[1], nearest[2], options)
            try_seed = nearest[2]
        return self._start(info, result, target, self.max_tries, try_seed)

    def _try(self, part: int, seed: int, options: dict[str, Any] | None) -> tuple[dict, WarmUp]:
        _, info = self.env.reset(
            seed=seed, options={**(options or {}), "ranges": self._ranges[part]}
        )
        if self._oracle is None:
            from envcomplex.sim.detectors.oracle import OracleDetector

            self._oracle = OracleDetector(*IMAGE_SIZE)
        return info, warm_up(self.env, thresholds=self.thresholds, oracle=self._oracle)

    def _start(self, info: dict, result: WarmUp, target: int, tries: int, seed: int):
        fire_reset(self.env)  # the hooks start from the warmed-up scene
        base = self.env.unwrapped
        if "speed" in info:  # highway-env's reset info, of the scene before the warm-up
            info["speed"] = float(base.vehicle.speed)
        info["dial"] = {
            "target": target,
            "level": result.level,
            "score": result.score,
            "hit": result.level == target and not result.crashed,
            "tries": tries,
            "seed": seed,
        }
        return base.observation_type.observe(), info


def check_levels(levels: Sequence[int]) -> tuple[int, ...]:
    """``levels`` as a sorted tuple of distinct ints in 0..4; else ValueError naming them."""
    try:
        given = list(levels)
        out = tuple(sorted({int(k) for k in given if not isinstance(k, bool) and int(k) == k}))
    except (TypeError, ValueError):
        given, out = [], ()
    if not out or len(out) != len(given) or not all(0 <= k < N_LEVELS for k in out):
        raise ValueError(f"levels must be distinct levels in 0..{N_LEVELS - 1}, got {levels!r}")
    return out


def _check_reachable(calibration: Calibration, levels: Sequence[int]) -> None:
    seen = calibration.levels
    never = [k for k in levels if seen[k] == 0]
    if never:
        tries = int(seen.sum()) + sum(p.crashed for p in calibration.parts)
        reachable = ", ".join(str(k) for k in range(N_LEVELS) if seen[k]) or "none"
        raise ValueError(
            f"level {', '.join(map(str, never))} cannot be reached in {calibration.env_id}: "
            f"not once in its {tries} calibration tries ({CALIBRATION_PATH.name}); "
            f"reachable: {reachable}"
        )


def _band_distance(score: float, level: int, thresholds: Sequence[float]) -> float:
    """How far ``score`` is from the band of ``level``, in units of the band below 1."""
    edges = [-math.inf, *thresholds, math.inf]
    lo, hi = edges[level], edges[level + 1]
    span = thresholds[-1] - thresholds[0]
    return 0.0 if lo <= score < hi else min(abs(score - lo), abs(score - hi)) / span


# -- the command ------------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    from envcomplex.cli import ArgumentParser, at_least

    p = ArgumentParser(
        prog="python -m envcomplex.sim.dial",
        description="Calibrate the complexity dial: the warm-up levels of seeded tries in each "
        "part of each env's default scenario ranges.",
    )
    p.add_argument(
        "--envs",
        nargs="+",
        default=["highway-fast-v0", "merge-v1", "roundabout-v1"],
        help="highway-env ids",
    )
    p.add_argument("--tries", type=at_least(1), default=360, help="tries per env")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=CALIBRATION_PATH, help="the calibration JSON")
    return p


def _main(argv: Sequence[str] | None) -> int:
    from tqdm import tqdm

    from envcomplex.cli import check_env_id
    from envcomplex.io import atomic_write_json

    args = _parser().parse_args(argv)
    for env_id in args.envs:
        check_env_id(env_id, "--envs")
    calibrations = []
    for env_id in args.envs:
        with tqdm(desc=env_id, unit="try", file=sys.stderr, mininterval=2.0) as bar:
            calibrations.append(calibrate(env_id, args.tries, args.seed, bar))
        seen = calibrations[-1].levels
        print(f"{env_id}: levels {seen.tolist()} of {seen.sum()} tries that did not crash")
    command = "python -m envcomplex.sim.dial " + " ".join(sys.argv[1:] if argv is None else argv)
    atomic_write_json(
        args.out,
        {
            "command": command.strip(),
            "seed": args.seed,
            "tries": args.tries,
            "calibrations": [c.to_dict() for c in calibrations],
        },
    )
    print(f"wrote {args.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    from envcomplex.cli import run

    return run(_main, argv)


__all__ = [
    "CALIBRATION_PATH",
    "Calibration",
    "ComplexityDial",
    "Part",
    "WarmUp",
    "calibrate",
    "check_levels",
    "load_calibrations",
    "parts_of",
    "warm_up",
]

if __name__ == "__main__":
    sys.exit(main())
