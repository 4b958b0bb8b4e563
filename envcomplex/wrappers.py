"""``ComplexityObservation``: the predicted driving-environment complexity as an observation.

The wrapper runs the paper's perception online inside a highway-env environment::

    env = ComplexityObservation(ScenarioRandomization(gym.make("highway-fast-v0")))
    obs, info = env.reset(seed=42)  # obs["kinematics"], obs["complexity"]; info["complexity"]

After every simulation step it records the ego's dynamics (:class:`DynamicsRecorder`) and,
at ``keyframe_hz``, takes a dashcam keyframe: the oracle keeps a snapshot of the scene, a
pixel detector gets a :class:`DashcamRenderer` frame at its ``frame_size`` (else 640x360).
At the end of each policy step the new keyframes (2 or 3) are detected and turned into heat
maps in one batch, the classifier's CNN runs on them only, and the transformers classify the
last 12 keyframes and ``window_s`` of dynamics once (:mod:`envcomplex.inference`). The
rubric (:mod:`envcomplex.sim.rubric`) scores the same keyframes from the oracle's boxes in
the 640x360 frame the dataset was labelled in, whatever the detector:
``info["complexity_true"]``.

A keyframe is taken at the first simulation step at or after each tick of a
``1 / keyframe_hz`` clock started at reset (highway-fast-v0 simulates at 5 Hz, so 3 Hz
keyframes are 0.2 or 0.4 s apart and never drift). Until the window is full the first
keyframe is repeated. Why these choices: docs/env.md.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from envcomplex.data.labels import N_LEVELS
from envcomplex.detection import Detection, make_detector
from envcomplex.heatmap import heat_maps
from envcomplex.inference import IncrementalEncoder
from envcomplex.model import ComplexityNet
from envcomplex.sim.dashcam import DashcamRenderer
from envcomplex.sim.detectors.oracle import OracleDetector
from envcomplex.sim.dynamics import DynamicsRecorder
from envcomplex.sim.hooks import SimulationStepHook
from envcomplex.sim.rubric import DEFAULT_THRESHOLDS, RubricWindow, score_to_level

FEATURES = ("probs", "level")
DEFAULT_IMAGE_SIZE = (640, 360)
COMPLEXITY_SPACE = gym.spaces.Box(0.0, 1.0, (N_LEVELS,), np.float32)  # probabilities or one-hot


class ComplexityObservation(gym.Wrapper):
    """Attach the classifier's complexity to a highway-env observation.

    Args:
        env: a highway-env environment (possibly wrapped, e.g. by ScenarioRandomization,
            whose scenario's ``condition`` the dashcam then uses).
        classifier: a :class:`ComplexityNet`, a path to its ``.safetensors``, or the name of
            shipped weights (``"sim"`` is ``envcomplex/weights/complexity-sim``). None runs
            no perception at all: the observation is ``{"kinematics"}`` only and ``info``
            carries just the rubric's ``complexity_true`` (what the ``baseline``,
            ``oracle`` and ``noise`` agents of ``benchmarks.compare_agents`` need).
        detector: a registered detector name (``"oracle"``, ``"yolo"``, ...) or an instance.
        feature: ``"probs"`` (the 5 class probabilities) or ``"level"`` (their arg-max as a
            one-hot).
        keyframe_hz: keyframes per second [Hz]; ``keyframe_hz * window_s`` must equal the
            classifier's ``n_keyframes`` (12).
        window_s: the classified window [s].
        flatten: one flat ``Box`` (kinematics then complexity) for ``MlpPolicy`` instead of
            the ``Dict``.
        image_size: the dashcam's ``(width, height)`` [px]; None: the detector's
            ``frame_size`` if it has one, else 640x360.
        rubric_thresholds: the rubric's level thresholds (``info["complexity_true"]``).
        torch_threads: set torch's intra-op threads to this (process-wide) unless None. One
            thread is several times faster for this batch-1 inference on a busy 2-core
            machine (4 ms instead of 50 ms a step); SB3's small MLPs lose nothing either.

    ``info["complexity"]`` is ``{"level": int, "probs": [5 floats], "expected": float}``,
    ``info["complexity_true"]`` the rubric's level of the same window and
    ``info["complexity_true_score"]`` its score.

    Example:
        >>> import highway_env  # noqa: F401
        >>> env = ComplexityObservation(gym.make("highway-fast-v0"))
        >>> obs, info = env.reset(seed=42)
        >>> obs["kinematics"].shape, obs["complexity"].shape
        ((5, 5), (5,))
        >>> obs, reward, terminated, truncated, info = env.step(1)
        >>> obs in env.observation_space, sorted(info["complexity"])
        (True, ['expected', 'level', 'probs'])
        >>> info["complexity_true"] in range(5), env.condition
        (True, 'day')
    """

    def __init__(
        self,
        env: gym.Env,
        classifier: str | ComplexityNet | None = "sim",
        detector: str | Any = "oracle",
        feature: str = "probs",
        keyframe_hz: float = 3.0,
        window_s: float = 4.0,
        flatten: bool = False,
        image_size: tuple[int, int] | None = None,
        rubric_thresholds: tuple[float, float, float, float] = DEFAULT_THRESHOLDS,
        torch_threads: int | None = 1,
    ) -> None:
        _check_arguments(env, feature, keyframe_hz, window_s, image_size, torch_threads)
        model = _load_classifier(classifier, keyframe_hz * window_s)
        super().__init__(env)
        self.feature, self.flatten = feature, flatten
        self.keyframe_hz, self.window_s = float(keyframe_hz), float(window_s)
        self.n_keyframes = int(round(self.keyframe_hz * self.window_s))
        self.rubric_thresholds = tuple(rubric_thresholds)
        self.image_size = DEFAULT_IMAGE_SIZE if image_size is None else tuple(image_size)
        self.perceives = model is not None
        self.model: ComplexityNet | None = model
        self.encoder: IncrementalEncoder | None = None
        self._renderer: DashcamRenderer | None = None
        if self.perceives:
            config = model.config
            self.detector = make_detector(detector) if isinstance(detector, str) else detector
            if image_size is None:  # the frame the detector's boxes are in, if it says
                self.image_size = tuple(getattr(self.detector, "frame_size", self.image_size))
            if self.detector.needs_pixels:
                self._renderer = DashcamRenderer(*self.image_size)
            self._heat_size = (config.heatmap_size[1], config.heatmap_size[0])  # (W, H)
            self._dyn_steps = config.dynamics_steps
            self.encoder = IncrementalEncoder(model, pad_with_first=True)
            self.last_heatmap = np.zeros(config.heatmap_size, np.float32)

        # the rubric's keyframe measurements; the oracle's boxes are its ground truth, in the
        # 640x360 frame the dataset was labelled in whatever the dashcam's size
        self._truth_size = DEFAULT_IMAGE_SIZE
        self._window = RubricWindow(self.n_keyframes, self._truth_size)
        self._truth_oracle = self._truth_oracle_for()
        self._detector_is_truth = self.perceives and self._truth_oracle is self.detector
        self._pending: list[Any] = []  # this policy step's keyframes: frames or detections
        self._pending_truth: list[Any] = []  # and the oracle's snapshots or boxes of them
        self.sim_hz = float(env.unwrapped.config["simulation_frequency"])
        n_sim = int(math.ceil(self.window_s * self.sim_hz)) + 2
        self.recorder = DynamicsRecorder(env, max_samples=n_sim)
        self._hook = SimulationStepHook(env, self._after_simulation_step)
        self._t_s = 0.0
        self._next_keyframe_s = 0.0
        self._initial_sample = np.zeros(4, np.float32)
        self.last_detection: Detection = Detection.empty()
        self.observation_space = self._make_observation_space(env.observation_space)
        if torch_threads is not None:  # process-wide: only once every argument is accepted
            import torch

            torch.set_num_threads(torch_threads)

    def _truth_oracle_for(self) -> OracleDetector | None:
        """The oracle whose snapshots give the rubric's boxes at ``_truth_size``; None where
        the dashcam's frame of the same 16:9 shape gives them itself."""
        if self._renderer is not None:
            w, h = self.image_size
            if round(h * self._truth_size[0] / w) == self._truth_size[1]:
                return None
            return OracleDetector(*self._truth_size)
        if (
            self.perceives
            and isinstance(self.detector, OracleDetector)
            and tuple(self.detector.frame_size) == self._truth_size
        ):
            return self.detector  # the oracle detector's boxes are them
        return OracleDetector(*self._truth_size)

    def _make_observation_space(self, base: gym.spaces.Box) -> gym.spaces.Space:
        """``{"kinematics"[, "complexity"]}``, or both flattened into one Box."""
        spaces = {"kinematics": base}
        if self.perceives:
            spaces["complexity"] = COMPLEXITY_SPACE
        if not self.flatten:
            return gym.spaces.Dict(spaces)
        low = np.concatenate([sp.low.ravel() for sp in spaces.values()]).astype(np.float32)
        high = np.concatenate([sp.high.ravel() for sp in spaces.values()]).astype(np.float32)
        return gym.spaces.Box(low, high, dtype=np.float32)

    # -- what happens inside the simulation -------------------------------------------------

    @property
    def condition(self) -> str:
        """The camera condition of the current scenario: ``"day"`` where no wrapper below
        keeps a ``scenario`` (no :class:`ScenarioRandomization`) or it has drawn none yet."""
        if not self.env.has_wrapper_attr("scenario"):
            return "day"
        scenario = self.env.get_wrapper_attr("scenario")
        return "day" if scenario is None else scenario.condition

    def _after_simulation_step(self, env: Any, dt: float) -> None:
        self._t_s += dt
        while self._t_s >= self._next_keyframe_s - 1e-9:
            self._take_keyframe()

    def _dynamics_window(self) -> np.ndarray:
        """The last ``window_s`` of dynamics at the model's rate, ``(T, 4)`` float32
        ``[a_x, v, a_y, yaw_rate]`` in the sample stores' frame (y and yaw to the left)."""
        samples = np.concatenate([self._initial_sample[None], self.recorder.samples])
        times = np.concatenate([[0.0], self.recorder.times_s])
        t = (
            self._t_s
            - self.window_s
            + np.arange(1, self._dyn_steps + 1) * (self.window_s / self._dyn_steps)
        )
        window = np.stack([np.interp(t, times, samples[:, k]) for k in range(4)], axis=1)
        # DynamicsRecorder follows highway-env's frame (a_y and yaw rate positive to the
        # right); sample stores follow BDD's ISO 8855 frame (positive to the left).
        window[:, 2:] *= -1.0
        return window.astype(np.float32)

    def _take_keyframe(self) -> None:
        """What must be taken now, while the simulation is in this state: the frame for a
        pixel detector, the boxes for another detector that reads the simulator, and for
        the rubric (and the oracle detector) the oracle's snapshot of the scene."""
        if self._renderer is not None:  # a pixel detector: the oracle's boxes come along
            if self._truth_oracle is None:
                frame, truth = self._renderer.render_with_objects(self.env, True, self._truth_size)
            else:  # a frame of another shape
                frame, truth = (
                    self._renderer.render(self.env),
                    self._truth_oracle.snapshot(self.env),
                )
            self._pending.append(frame)
        else:
            truth = self._truth_oracle.snapshot(self.env)
            if self.perceives and not self._detector_is_truth:
                self._pending.append(self.detector.detect_env(self.env))
        self._pending_truth.append(truth)
        self._next_keyframe_s += 1.0 / self.keyframe_hz

    def _finish_keyframes(self) -> None:
        """Measure the keyframes taken since the last call for the rubric, then detect,
        heat-map and encode them; each stage batched over the keyframes."""
        if not self._pending_truth:
            return
        truth, self._pending_truth = self._pending_truth, []
        if self._truth_oracle is not None:
            truth = self._truth_oracle.detect_snapshots(truth)
        self._window.extend(t.boxes for t in truth)
        if not self.perceives:
            return
        pending, self._pending = self._pending, []
        if self._detector_is_truth:
            detections = truth
        elif self.detector.needs_pixels:
            detections = self.detector.detect(pending)
        else:
            detections = pending
        heat = heat_maps(
            [d.boxes for d in detections],
            [d.categories for d in detections],
            self.image_size,
            self._heat_size,
        )
        self.encoder.extend(heat)
        self.last_detection, self.last_heatmap = detections[-1], heat[-1]

    # -- gymnasium ----------------------------------------------------------------------------

    def _predicted(self) -> tuple[np.ndarray, dict[str, Any]]:
        """The classifier's feature and its ``info["complexity"]``."""
        probs = self.encoder.classify(self._dynamics_window())
        level = int(np.argmax(probs))
        info = {
            "level": level,
            "probs": [float(p) for p in probs],
            "expected": float(np.dot(probs, np.arange(N_LEVELS))),
        }
        feature = probs if self.feature == "probs" else np.eye(N_LEVELS)[level]
        return np.asarray(feature, np.float32), info

    def _observation(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        self._finish_keyframes()
        score = self._window.score(crashed=bool(self.env.unwrapped.vehicle.crashed))
        info["complexity_true"] = score_to_level(score, self.rubric_thresholds)
        info["complexity_true_score"] = score
        out = {"kinematics": obs}
        if self.perceives:
            out["complexity"], info["complexity"] = self._predicted()
        if self.flatten:
            return np.concatenate([np.asarray(v, np.float32).ravel() for v in out.values()])
        return out

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if self.encoder is not None:
            self.encoder.reset()
        self._pending.clear()
        self._pending_truth.clear()
        self._window.clear()
        self._t_s, self._next_keyframe_s = 0.0, 0.0
        obs, info = self.env.reset(seed=seed, options=options)
        if self._renderer is not None:
            self._renderer.condition = self.condition
        ego = self.env.unwrapped.vehicle
        self._initial_sample = np.array([0.0, ego.speed, 0.0, 0.0], np.float32)  # at rest: no a
        self._take_keyframe()
        return self._observation(obs, info), info

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._observation(obs, info), reward, terminated, truncated, info

    def close(self) -> None:
        self._hook.remove()
        self.recorder.close()
        super().close()


def _check_arguments(
    env: gym.Env,
    feature: str,
    keyframe_hz: float,
    window_s: float,
    image_size: tuple[int, int] | None,
    torch_threads: int | None,
) -> None:
    """Raise ``ValueError``/``TypeError`` on a bad argument, before anything is changed."""
    if feature not in FEATURES:
        raise ValueError(f"feature must be one of {FEATURES}, got {feature!r}")
    if keyframe_hz <= 0 or window_s <= 0:
        raise ValueError(f"keyframe_hz and window_s must be > 0, got {keyframe_hz}, {window_s}")
    if round(keyframe_hz * window_s) < 1:
        raise ValueError(f"keyframe_hz * window_s gives no keyframe: {keyframe_hz} * {window_s}")
    if image_size is not None and (len(image_size) != 2 or min(image_size) < 1):
        raise ValueError(f"image_size must be (width, height) in pixels, got {image_size!r}")
    if torch_threads is not None and (
        not isinstance(torch_threads, (int, np.integer))
        or isinstance(torch_threads, bool)
        or torch_threads < 1
    ):
        raise ValueError(f"torch_threads must be None or an int >= 1, got {torch_threads!r}")
    if not isinstance(env.observation_space, gym.spaces.Box):
        raise TypeError(
            f"ComplexityObservation needs a Box observation, got {env.observation_space}"
        )


def _load_classifier(
    classifier: str | ComplexityNet | None, n_keyframes: float
) -> ComplexityNet | None:
    """The classifier in eval mode (None for none), checked to take ``n_keyframes``."""
    if classifier is None:
        return None
    if isinstance(classifier, ComplexityNet):
        model = classifier.eval()
    else:
        model = ComplexityNet.from_pretrained(
            "complexity-sim" if classifier == "sim" else classifier
        )
    if not math.isclose(n_keyframes, model.config.n_keyframes):
        raise ValueError(
            f"keyframe_hz * window_s = {n_keyframes:g} keyframes, but the classifier "
            f"takes {model.config.n_keyframes}"
        )
    return model


__all__ = ["COMPLEXITY_SPACE", "FEATURES", "ComplexityObservation"]
