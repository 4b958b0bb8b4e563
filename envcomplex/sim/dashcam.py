"""``DashcamRenderer``: what a forward camera on highway-env's ego vehicle would see.

The renderer draws with OpenCV alone (no pygame display, no ``SDL_VIDEODRIVER``): sky and
verge, the road surface of every lane ahead (lane centre lines sampled through
``lane.position(s, r)`` and ``lane.width_at(s)``, so the curved lanes of merge and roundabout
work), lane markings after the lanes' ``line_types``, and every vehicle and obstacle ahead as
a shaded 3D box (highway-env's length and width, 1.5 m high, its colour) with windows and
lamps, drawn far to near so near ones occlude, clipped at the near plane. A condition
(``day``, ``night``, ``rain``; see ``envcomplex.sim.conditions``) sets palette and
degradations.

Resolution changes the sampling, not the scene: the degradations are set for a frame
``REFERENCE_WIDTH`` (640) px wide and scale with the width, so that a frame drawn at
320x180 looks like the 640x360 frame shrunk (sensor noise std, rain streak brightness and
blur, lamp halo size, the smallest reported box all scale by ``width / 640``; shrinking
averages the noise of 2x2 pixels, which halves its std).

``visible_objects`` draws the same boxes, in the same order, into an id buffer and returns
the extent of each object's visible pixels: fully occluded or out-of-frame objects are gone,
partly occluded ones keep their visible extent. The oracle detector is built on it.
"""

from __future__ import annotations

import functools
import math
import weakref
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from envcomplex.detection.base import Detection
from envcomplex.sim.camera import Camera, CameraConfig, clip_near, project_polygon
from envcomplex.sim.conditions import Condition, get_condition

VEHICLE_HEIGHT_M = 1.5
_SURFACE_STEP_M = 2.0  # sampling of curved lanes [m]
_DASH_LENGTH_M = 3.0
_DASH_PERIOD_M = 9.0
_MARKING_WIDTH_M = 0.15
_SHIFT = 2  # fixed-point bits of the polygon vertices handed to OpenCV (quarter pixels)
_NOISE_BANK = 4
REFERENCE_WIDTH = 640  # [px] the width the conditions' degradations are set for
_GEOMETRY_CACHE = 16  # road layouts kept per renderer
# what _prepare_layers makes for a condition (kept per condition: a reset may switch it)
_LAYER_ATTRS = (
    "_background",
    "_ground_keep",
    "_ground_fog",
    "_apply_ground_fog",
    "_noise",
    "_streaks",
    "_headlight",
)

# Faces of a box as indices into its 8 corners (bottom: rear-left, rear-right, front-right,
# front-left; top: the same + 4), each ordered bottom-a, bottom-b, top-b, top-a.
_FACES = {
    "rear": (0, 1, 5, 4),
    "front": (2, 3, 7, 6),
    "right": (1, 2, 6, 5),
    "left": (3, 0, 4, 7),
    "top": (4, 5, 6, 7),
}
_SHADE = {"rear": 0.85, "front": 0.85, "right": 0.7, "left": 0.6, "top": 1.0}


def _vehicle_colour_bgr(vehicle: object) -> np.ndarray:
    from highway_env.vehicle.graphics import VehicleGraphics  # pygame import, only when drawing

    r, g, b = VehicleGraphics.get_color(vehicle)[:3]
    return np.array([b, g, r], dtype=np.float64)


@functools.cache
def _traffic_classes() -> tuple[type, type]:
    from highway_env.vehicle.kinematics import Vehicle
    from highway_env.vehicle.objects import Obstacle

    return Vehicle, Obstacle


def _category(obj: object) -> str | None:
    vehicle, obstacle = _traffic_classes()
    if isinstance(obj, vehicle):
        return "car"
    if isinstance(obj, obstacle):
        return "obstacle"
    return None  # landmarks and other non-traffic objects are not drawn


@dataclass
class _Geometry:
    """World-frame ground quads of one road network, built once and reused."""

    surface: np.ndarray  # (Q, 4, 2) [m]
    markings: np.ndarray  # (M, 4, 2) [m]
    # the centre of each quad and the radius of a circle around it holding its corners
    surface_bounds: tuple[np.ndarray, np.ndarray] = field(init=False)
    marking_bounds: tuple[np.ndarray, np.ndarray] = field(init=False)

    def __post_init__(self) -> None:
        self.surface_bounds = _bounds(self.surface)
        self.marking_bounds = _bounds(self.markings)


def _bounds(quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres ``(Q, 2)`` and radii ``(Q,)`` of ground quads ``(Q, 4, 2)``."""
    centres = quads.mean(1)
    return centres, np.linalg.norm(quads - centres[:, None], axis=2).max(1, initial=0.0)


def _lane_samples(lane: object, step_m: float) -> np.ndarray:
    from highway_env.road.lane import SineLane, StraightLane

    length = float(lane.length)
    if isinstance(lane, StraightLane) and not isinstance(lane, SineLane):
        return np.array([0.0, length])
    n = max(2, int(math.ceil(length / step_m)) + 1)
    return np.linspace(0.0, length, n)


def _strip(lane: object, s: np.ndarray, lat_a: np.ndarray, lat_b: np.ndarray) -> np.ndarray:
    """Quads ``(len(s) - 1, 4, 2)`` between lateral offsets ``lat_a`` and ``lat_b`` along ``s``."""
    a = np.array([lane.position(si, la) for si, la in zip(s, lat_a)])
    b = np.array([lane.position(si, lb) for si, lb in zip(s, lat_b)])
    return np.stack([a[:-1], a[1:], b[1:], b[:-1]], 1)


def _layout(network: object) -> tuple:
    """What the ground geometry of a road network depends on, hashable: per lane its class,
    length, the centre and edge points at its start, middle and end, and its line types."""
    key = []
    for lane in network.lanes_list():
        length = float(lane.length)
        points = [
            lane.position(s, lat)
            for s in (0.0, length / 2, length)
            for lat in (0.0, lane.width_at(s) / 2)
        ]
        key.append(
            (
                type(lane).__name__,
                round(length, 3),
                tuple(np.round(np.ravel(points), 3).tolist()),
                tuple(str(t) for t in (lane.line_types or ())),
            )
        )
    return tuple(key)


def _build_geometry(network: object) -> _Geometry:
    from highway_env.road.lane import LineType

    surface, markings = [], []
    for lane in network.lanes_list():
        s = _lane_samples(lane, _SURFACE_STEP_M)
        half = np.array([lane.width_at(si) / 2.0 for si in s])
        surface.append(_strip(lane, s, -half, half))
        for side, line_type in enumerate(lane.line_types or ()):
            sign = -1.0 if side == 0 else 1.0
            if line_type in (LineType.CONTINUOUS, LineType.CONTINUOUS_LINE):
                lat = sign * half
                markings.append(
                    _strip(lane, s, lat - _MARKING_WIDTH_M / 2, lat + _MARKING_WIDTH_M / 2)
                )
            elif line_type == LineType.STRIPED:
                starts = np.arange(0.0, float(lane.length) - _DASH_LENGTH_M, _DASH_PERIOD_M)
                for s0 in starts:
                    ds = np.array([s0, s0 + _DASH_LENGTH_M])
                    lat = sign * np.array([lane.width_at(x) / 2.0 for x in ds])
                    markings.append(
                        _strip(lane, ds, lat - _MARKING_WIDTH_M / 2, lat + _MARKING_WIDTH_M / 2)
                    )
    cat = lambda parts: np.concatenate(parts) if parts else np.zeros((0, 4, 2))  # noqa: E731
    return _Geometry(surface=cat(surface), markings=cat(markings))


_NO_COLOUR = np.zeros(3)


@dataclass
class _Object:
    """One vehicle or obstacle as the camera sees it."""

    category: str
    distance_m: float
    colour: np.ndarray  # BGR float, before shading and fog
    corners: np.ndarray  # (8, 3) camera frame
    faces: list[tuple[str, np.ndarray]] = field(default_factory=list)  # visible, camera frame
    px: np.ndarray | None = None  # (K, 2) float [px]: the 8 corners, or the clipped faces
    hull: np.ndarray | None = None  # (K, 2) int32 fixed-point silhouette
    height_px: float = 0.0  # apparent height [px]


@dataclass
class _Scene:
    camera: Camera
    objects: list[_Object]  # far to near


@dataclass(frozen=True)
class Snapshot:
    """What a dashcam view depends on, read from the simulator at one instant."""

    camera: Camera  # the dashcam's pose
    objects: list[tuple[object, str]]  # every vehicle and obstacle but the ego, and its category
    state: np.ndarray  # (N, 5) float64: x, y [m], heading [rad], length, width [m] of each


class DashcamRenderer:
    """A forward dashcam on the ego vehicle of a highway-env environment.

    Args:
        width, height: image size [px] (16:9 by default, like BDD100K).
        condition: ``"day"``, ``"night"`` or ``"rain"``; may be changed later.
        seed: seeds the sensor noise and rain streaks.
        min_box_px: objects whose visible extent is narrower or lower than this [px] are not
            reported by ``visible_objects`` (they are still drawn); None: 4 px at 640 px
            width, scaled with the width (2 px at 320).
        camera: intrinsics and mounting; ``width``/``height`` override its size.

    Example:
        >>> import gymnasium as gym, highway_env
        >>> env = gym.make("highway-fast-v0")
        >>> _ = env.reset(seed=42)
        >>> cam = DashcamRenderer(640, 360, condition="night")
        >>> cam.render(env).shape, cam.render(env).dtype
        ((360, 640, 3), dtype('uint8'))
        >>> cam.visible_objects(env).boxes.shape[1]
        4
    """

    def __init__(
        self,
        width: int = 640,
        height: int = 360,
        condition: str = "day",
        seed: int = 0,
        min_box_px: float | None = None,
        camera: CameraConfig | None = None,
    ) -> None:
        base = camera or CameraConfig()
        self.camera_config = CameraConfig(
            **{**base.__dict__, "width": width, "height": height}  # validates the size
        )
        self.scale = width / REFERENCE_WIDTH  # of the degradations, see the module docstring
        if min_box_px is None:
            min_box_px = 4.0 * self.scale
        if not min_box_px >= 0:
            raise ValueError(f"min_box_px must be >= 0, got {min_box_px!r}")
        self.min_box_px = float(min_box_px)
        self._rng = np.random.default_rng(seed)
        self._geometry_key: weakref.ref | None = None
        self._geometry: _Geometry | None = None
        self._geometries: dict[tuple, _Geometry] = {}  # by road layout, across resets
        self._layers: dict[str, dict[str, Any]] = {}  # by condition
        self.condition = condition

    # ----------------------------------------------------------------------------- condition
    @property
    def condition(self) -> str:
        """The name of the current condition."""
        return self._condition.name

    @condition.setter
    def condition(self, name: str) -> None:
        self._condition: Condition = get_condition(name)
        if name not in self._layers:
            self._prepare_layers()
            self._layers[name] = {k: getattr(self, k) for k in _LAYER_ATTRS}
        self.__dict__.update(self._layers[name])

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` of the frames [px]."""
        return self.camera_config.width, self.camera_config.height

    def _prepare_layers(self) -> None:
        """Precompute what does not change between frames: background, noise, streaks."""
        c, (w, h), k = self._condition, self.size, self.scale
        horizon = int(round(self.camera_config.horizon_v))
        rows = np.zeros((h, 3), dtype=np.float64)
        t = np.linspace(0.0, 1.0, max(horizon, 1))[:, None]
        rows[:horizon] = (1 - t) * np.array(c.sky_top) + t * np.array(c.sky_horizon)
        rows[horizon:] = c.ground
        self._background = np.ascontiguousarray(
            np.broadcast_to(rows[:, None, :], (h, w, 3)).round().astype(np.uint8)
        )
        # Fog over the ground: a flat road at row v is f * h / (v - cy) metres away.
        v = np.arange(h, dtype=np.float64) + 0.5 - self.camera_config.horizon_v
        with np.errstate(divide="ignore"):
            dist = np.where(
                v > 0, self.camera_config.focal_px * self.camera_config.mount_height_m / v, np.inf
            )
        if math.isinf(c.visibility_m):
            fog_k = np.zeros(h)
        else:
            fog_k = np.where(np.isinf(dist), 1.0, 1.0 - np.exp(-dist / c.visibility_m))
        fog_k[:horizon] = 0.0
        self._ground_keep = np.round((1.0 - fog_k) * 256).astype(np.uint16)[:, None, None]
        self._ground_fog = np.round(fog_k[:, None] * np.array(c.fog) * 256).astype(np.uint16)[
            :, None, :
        ]
        self._apply_ground_fog = bool(fog_k.max() > 0.02)
        rng = np.random.default_rng(12345)  # layers are fixed; per-frame choice uses self._rng
        self._noise = []
        if c.noise_std > 0:
            for _ in range(_NOISE_BANK):
                std = c.noise_std * k
                n = rng.normal(0.0, std, (h, w, 1)).repeat(3, axis=2)
                n += rng.normal(0.0, std * 0.3, (h, w, 3))  # a little colour noise
                n = np.clip(np.round(n), -255, 255)
                self._noise.append(
                    (np.clip(n, 0, 255).astype(np.uint8), np.clip(-n, 0, 255).astype(np.uint8))
                )
        self._streaks = []
        for _ in range(_NOISE_BANK if c.streaks else 0):
            layer = np.zeros((h, w, 3), dtype=np.uint8)
            for _ in range(c.streaks):
                x, y = rng.uniform(0, w), rng.uniform(0, h)
                length = rng.uniform(0.04, 0.12) * h
                dx = length * 0.25
                # a 1 px streak at 640 px width; narrower frames draw it fainter, wider thicker
                grey = int(rng.uniform(40, 90) * min(k, 1.0))
                thick = max(1, round(k))
                end = (int(x + dx), int(y + length))
                cv2.line(layer, (int(x), int(y)), end, (grey,) * 3, thick)
            self._streaks.append(layer)
        self._headlight = None
        if c.headlight_gain > 0:
            yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
            r = np.hypot((xx - w / 2) / (0.45 * w), (yy - h) / (0.38 * h))
            pool = c.headlight_gain * np.exp(-(r**2) * 2.0) * (yy > self.camera_config.horizon_v)
            self._headlight = np.repeat(pool[:, :, None], 3, axis=2).round().astype(np.uint8)

    # ------------------------------------------------------------------------------- scene
    def _road_geometry(self, road: object) -> _Geometry:
        network = road.network
        if self._geometry_key is None or self._geometry_key() is not network:
            # every reset makes a new network, mostly of a layout seen before
            layout = _layout(network)
            if layout not in self._geometries:
                if len(self._geometries) >= _GEOMETRY_CACHE:
                    self._geometries.pop(next(iter(self._geometries)))
                self._geometries[layout] = _build_geometry(network)
            self._geometry = self._geometries[layout]
            self._geometry_key = weakref.ref(network)
        return self._geometry

    def snapshot(self, env: object) -> Snapshot:
        """What the view of ``env``'s current state depends on, without computing it: the
        dashcam's pose and every vehicle's and obstacle's pose and size. Cheap; the views of
        several snapshots are then computed together (:meth:`visible_objects_of`)."""
        base = getattr(env, "unwrapped", env)
        ego = getattr(base, "vehicle", None)
        road = getattr(base, "road", None)
        if ego is None or road is None:
            raise RuntimeError(
                f"{type(base).__name__} has no ego vehicle or road yet: call env.reset() first"
            )
        others = [
            (o, cat)
            for o in list(road.vehicles) + list(road.objects)
            if o is not ego and (cat := _category(o)) is not None
        ]
        state = np.array(
            [
                (*o.position, o.heading, getattr(o, "LENGTH", 5.0), getattr(o, "WIDTH", 2.0))
                for o, _ in others
            ],
            dtype=np.float64,
        ).reshape(-1, 5)
        return Snapshot(Camera.on_vehicle(self.camera_config, ego), others, state)

    def _scene(self, env: object, shaded: bool = True) -> _Scene:
        """The objects in view, far to near; without ``shaded`` only their silhouettes
        (what ``visible_objects`` needs: no faces, no colours)."""
        return self._scenes([self.snapshot(env)], shaded)[0]

    def _scenes(self, snapshots: list[Snapshot], shaded: bool) -> list[_Scene]:
        """The scenes of several snapshots, their geometry computed in one pass."""
        scenes = [_Scene(snap.camera, []) for snap in snapshots]
        counts = [len(snap.state) for snap in snapshots]
        if not sum(counts):
            return scenes
        cfg = self.camera_config
        camera = Camera.stacked([snap.camera for snap in snapshots], counts)
        owner = np.repeat(np.arange(len(snapshots)), counts)  # (N,) the snapshot of each
        others = [item for snap in snapshots for item in snap.objects]
        state = np.concatenate([snap.state for snap in snapshots])  # (N, 5)
        pos, heading = state[:, :2], state[:, 2]
        fwd = np.stack([np.cos(heading), np.sin(heading)], 1)  # (N, 2)
        right = np.stack([-fwd[:, 1], fwd[:, 0]], 1)
        sx = np.array([-1, -1, 1, 1])[None, :, None] * (state[:, 3] / 2)[:, None, None]
        sy = np.array([-1, 1, 1, -1])[None, :, None] * (state[:, 4] / 2)[:, None, None]
        ground = pos[:, None, :] + sx * fwd[:, None, :] + sy * right[:, None, :]  # (N, 4, 2)
        corners = np.concatenate(
            [
                np.concatenate([ground, np.zeros((len(state), 4, 1))], 2),
                np.concatenate([ground, np.full((len(state), 4, 1), VEHICLE_HEIGHT_M)], 2),
            ],
            1,
        )  # (N, 8, 3) world
        cam = camera.to_camera(corners)  # (N, 8, 3)
        z = cam[..., 2]
        centre = cam.mean(1)
        distance = np.linalg.norm(centre, axis=1)
        keep = (z.max(1) > cfg.near_m) & (distance < cfg.far_m)
        if shaded:  # outward normals of the faces in the camera frame, (N, 5, 3), _FACES order
            zeros = np.zeros((len(pos), 1, 1))
            f_cam = camera.to_camera(np.concatenate([(pos + fwd)[:, None], zeros], 2))[:, 0]
            f_cam -= camera.to_camera(np.concatenate([pos[:, None], zeros], 2))[:, 0]
            r_cam = np.stack([f_cam[:, 2], np.zeros(len(pos)), -f_cam[:, 0]], 1)  # (Z, -X)
            up = np.broadcast_to(np.array([0.0, -1.0, 0.0]), f_cam.shape)
            normals = np.stack([-f_cam, f_cam, r_cam, -r_cam, up], 1)
            first = cam[:, [idx[0] for idx in _FACES.values()]]  # (N, 5, 3)
            seen = np.einsum("nfk,nfk->nf", normals, -first) > 0  # the camera is outside
        names = list(_FACES)
        kept = np.flatnonzero(keep)
        order = kept[np.lexsort((-distance[kept], owner[kept]))]  # by snapshot, far to near
        whole = z[order].min(1) >= cfg.near_m  # wholly beyond the near plane: project at once
        with np.errstate(divide="ignore", invalid="ignore"):
            px_all = camera.project(cam[order])  # (K, 8, 2), kept where whole
            lo, hi = px_all.min(1), px_all.max(1)  # (K, 2)
        pxs, fixed = list(px_all), list(_fixed(np.where(whole[:, None, None], px_all, 0.0)))
        for k in np.flatnonzero(~whole):  # crossing the near plane: clip each face first
            clipped = [clip_near(cam[order[k], list(idx)], cfg.near_m) for idx in _FACES.values()]
            pxs[k] = camera.project(np.concatenate(clipped))
            fixed[k], lo[k], hi[k] = _fixed(pxs[k]), pxs[k].min(0), pxs[k].max(0)
        in_frame = (hi[:, 0] >= 0) & (lo[:, 0] < cfg.width) & (hi[:, 1] >= 0)
        in_frame &= lo[:, 1] < cfg.height
        for k in np.flatnonzero(in_frame):
            i = order[k]
            obj, cat = others[i]
            o = _Object(cat, float(distance[i]), _NO_COLOUR, cam[i])
            if shaded:
                o.colour = _vehicle_colour_bgr(obj)
                o.faces = [
                    (names[f], cam[i, list(_FACES[names[f]])]) for f in np.flatnonzero(seen[i])
                ]
            o.px, o.hull = pxs[k], cv2.convexHull(fixed[k])
            o.height_px = float(hi[k, 1] - lo[k, 1])
            scenes[owner[i]].objects.append(o)
        return scenes

    # ------------------------------------------------------------------------------- render
    def render(self, env: object) -> np.ndarray:
        """The dashcam frame of ``env``'s ego vehicle, ``(H, W, 3)`` uint8 BGR."""
        frame, _ = self.render_with_objects(env, objects=False)
        return frame

    def visible_objects(self, env: object) -> Detection:
        """The visible extent of every vehicle and obstacle in the frame ``render`` draws."""
        return self._visible(self._scene(env, shaded=False))

    def visible_objects_of(self, snapshots: list[Snapshot]) -> list[Detection]:
        """``visible_objects`` of the states several :meth:`snapshot` calls kept, computed
        together: the same boxes as one call per state, at a fraction of the cost."""
        snapshots = list(snapshots)
        for j, snap in enumerate(snapshots):
            if snap.camera.config != self.camera_config:
                raise ValueError(
                    f"snapshot {j} was taken by a renderer of another camera "
                    f"({snap.camera.config.width}x{snap.camera.config.height}) than this "
                    f"{self.size[0]}x{self.size[1]} one"
                )
        return [self._visible(scene) for scene in self._scenes(snapshots, shaded=False)]

    def render_with_objects(
        self, env: object, objects: bool = True, objects_size: tuple[int, int] | None = None
    ) -> tuple[np.ndarray, Detection | None]:
        """``render`` and ``visible_objects`` of one state, sharing the scene between them.

        ``objects_size``: give the boxes in a frame of this size instead (the same aspect
        ratio): exactly what a renderer of that size would report, ``min_box_px`` scaled
        alike. ComplexityObservation draws 320x180 frames for YOLO and measures the rubric
        in the 640x360 frame the dataset was labelled in.
        """
        scale = 1.0
        if objects_size is not None and tuple(objects_size) != self.size:
            (w, h), (ow, oh) = self.size, objects_size
            scale = ow / w
            if oh != round(h * scale):
                raise ValueError(f"objects_size {objects_size} is not the shape of {w}x{h}")
        scene = self._scene(env)
        frame = self._draw(scene, self._road_geometry(getattr(env, "unwrapped", env).road))
        return frame, (self._visible(scene, scale) if objects else None)

    def _draw(self, scene: _Scene, geometry: _Geometry) -> np.ndarray:
        c = self._condition
        frame = self._background.copy()
        _fill_ground_quads(frame, scene.camera, geometry.surface, c.road, geometry.surface_bounds)
        _fill_ground_quads(
            frame, scene.camera, geometry.markings, c.marking, geometry.marking_bounds
        )
        if self._apply_ground_fog:
            ground = frame[int(round(self.camera_config.horizon_v)) :]
            h0 = frame.shape[0] - ground.shape[0]
            mixed = (ground * self._ground_keep[h0:] + self._ground_fog[h0:]) >> 8
            ground[...] = mixed.astype(np.uint8)
        for obj in scene.objects:
            self._draw_object(frame, scene.camera, obj)
        if self._headlight is not None:
            cv2.add(frame, self._headlight, dst=frame)
        if c.contrast < 1.0:
            cv2.addWeighted(frame, c.contrast, _solid(frame, c.fog), 1.0 - c.contrast, 0, frame)
        if self._streaks:
            cv2.add(frame, self._streaks[self._rng.integers(len(self._streaks))], dst=frame)
        blur = round(c.blur_px * self.scale)
        if blur > 1:
            cv2.blur(frame, (blur, blur), dst=frame)
        if self._noise:
            pos, neg = self._noise[self._rng.integers(len(self._noise))]
            cv2.add(frame, pos, dst=frame)
            cv2.subtract(frame, neg, dst=frame)
        return frame

    def _draw_object(self, frame: np.ndarray, camera: Camera, obj: _Object) -> None:
        c = self._condition
        base = obj.colour * c.vehicle_gain
        is_car = obj.category == "car"
        # wholly beyond the near plane (the usual case): the scene projected its 8 corners
        whole = obj.corners[:, 2].min() >= camera.config.near_m
        corners_px = _fixed(obj.px) if whole else None
        for name, face in obj.faces:
            colour = c.fade(base * _SHADE[name], obj.distance_m)
            _fill(frame, camera, face, colour, corners_px[list(_FACES[name])] if whole else None)
            if not is_car or name not in ("rear", "front") or obj.height_px < 8 * self.scale:
                continue
            # windows (the upper part of the rear / front face, inset) and two lamps
            patches = _face_patches(face)  # glass, lamp, lamp
            patches_px = _fixed(camera.project(patches)) if whole else [None] * len(patches)
            glass = c.fade(np.array([60.0, 45.0, 40.0]) * max(c.vehicle_gain, 0.4), obj.distance_m)
            _fill(frame, camera, patches[0], glass, patches_px[0])
            lamp = (40.0, 40.0, 200.0) if name == "rear" else (200.0, 235.0, 240.0)
            lamp_colour = c.fade(np.array(lamp) * (1.0 if c.lamps else 0.7), obj.distance_m)
            for patch, patch_px in zip(patches[1:], patches_px[1:]):
                if c.lamps:
                    self._glow(frame, camera, patch, np.array(lamp), obj.distance_m)
                _fill(frame, camera, patch, lamp_colour, patch_px)

    def _glow(
        self, frame: np.ndarray, camera: Camera, patch: np.ndarray, lamp: np.ndarray, dist: float
    ) -> None:
        centre = patch.mean(0)
        if centre[2] <= self.camera_config.near_m:
            return
        u, v = camera.project(centre)
        radius = min(self.camera_config.focal_px * 0.12 / centre[2], 12.0 * self.scale)
        if radius < 0.7 * self.scale:
            return
        halo = np.clip(lamp * 0.55, 0, 255)
        visibility = math.exp(-dist / 600.0)  # lamps carry much farther than surfaces
        for scale, col in ((2.2, halo * 0.6), (1.4, halo), (0.8, lamp)):
            cv2.circle(
                frame,
                (int(u * 4), int(v * 4)),
                max(int(radius * scale * 4), 2),
                tuple(float(x) * visibility for x in col),
                -1,
                cv2.LINE_AA,
                _SHIFT,
            )

    def _visible(self, scene: _Scene, scale: float = 1.0) -> Detection:
        """The visible extents, in this frame's pixels or in a frame ``scale`` times as wide
        (the projection is linear in the size: the same as a renderer of that size)."""
        w, h = self.size
        min_box, hulls = self.min_box_px, [obj.hull for obj in scene.objects]
        if scale != 1.0:
            w, h, min_box = round(w * scale), round(h * scale), min_box * scale
            hulls = [cv2.convexHull(_fixed(obj.px * scale)) for obj in scene.objects]
        ids = np.zeros((h, w), dtype=np.uint16)
        for k, hull in enumerate(hulls, start=1):
            cv2.fillConvexPoly(ids, hull, k, cv2.LINE_8, _SHIFT)
        boxes, categories = [], []
        for k, (obj, hull) in enumerate(zip(scene.objects, hulls), start=1):
            x, y, bw, bh = cv2.boundingRect(hull)  # in fixed point
            x0, y0 = max(x >> _SHIFT, 0), max(y >> _SHIFT, 0)
            x1, y1 = min(((x + bw) >> _SHIFT) + 2, w), min(((y + bh) >> _SHIFT) + 2, h)
            if x1 <= x0 or y1 <= y0:
                continue
            # the bounding rectangle of the pixels that still show object k
            vx, vy, vw, vh = cv2.boundingRect(cv2.compare(ids[y0:y1, x0:x1], k, cv2.CMP_EQ))
            if vw == 0:
                continue  # fully occluded
            box = [x0 + vx, y0 + vy, x0 + vx + vw, y0 + vy + vh]
            if box[2] - box[0] < min_box or box[3] - box[1] < min_box:
                continue
            boxes.append(box)
            categories.append(obj.category)
        return Detection(
            np.array(boxes, dtype=np.float32).reshape(-1, 4),
            categories,
            np.ones(len(boxes), dtype=np.float32),
        )


def _fixed(px: np.ndarray) -> np.ndarray:
    """Pixels -> int32 fixed point with ``_SHIFT`` fractional bits, as OpenCV takes them."""
    return np.round(px * (1 << _SHIFT)).astype(np.int32)


def _solid(frame: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    out = np.empty_like(frame)
    out[...] = colour
    return out


# the window and the two lamps of a rear or front face: [a0, a1] x [b0, b1] (across, up)
_PATCHES = ((0.12, 0.88, 0.55, 0.9), (0.04, 0.2, 0.3, 0.45), (0.8, 0.96, 0.3, 0.45))
_PATCH_A = np.array([[a0, a1, a1, a0] for a0, a1, _, _ in _PATCHES])[..., None]  # (3, 4, 1)
_PATCH_B = np.array([[b0, b0, b1, b1] for _, _, b0, b1 in _PATCHES])[..., None]


def _face_patches(face: np.ndarray) -> np.ndarray:
    """The ``_PATCHES`` sub-rectangles of a face ``(4, 3)``, ``(3, 4, 3)``."""
    o, across, up = face[0], face[1] - face[0], face[3] - face[0]
    return o + _PATCH_A * across + _PATCH_B * up


def _fill(
    frame: np.ndarray,
    camera: Camera,
    polygon_cam: np.ndarray,
    colour: np.ndarray,
    polygon_px: np.ndarray | None = None,
) -> None:
    """Fill a camera-frame polygon, clipped at the near plane, with a BGR float colour
    (anti-aliased); ``polygon_px``: its fixed-point projection, already made (the polygon
    lies wholly beyond the near plane)."""
    if polygon_px is None:
        projected = project_polygon(camera, polygon_cam)
        if projected is None:
            return
        polygon_px = _fixed(projected)
    colour = tuple(float(x) for x in np.clip(colour, 0, 255))
    cv2.fillPoly(frame, [polygon_px], colour, cv2.LINE_AA, _SHIFT)


def _fill_ground_quads(
    frame: np.ndarray,
    camera: Camera,
    quads: np.ndarray,
    colour: tuple[int, int, int],
    bounds: tuple[np.ndarray, np.ndarray],
) -> None:
    """Fill road-plane quads ``(Q, 4, 2)``: the ones wholly ahead in one call, others clipped.
    With their ``bounds`` (centres and radii), quads that cannot reach between the near and
    the far plane are dropped before any projection (a highway has thousands of dashes)."""
    cfg = camera.config
    if len(quads):
        centres, radii = bounds
        depth = (centres - camera.origin) @ camera.forward  # of the centres [m]
        quads = quads[(depth + radii >= cfg.near_m) & (depth - radii < cfg.far_m)]
    if not len(quads):
        return
    cam = camera.ground_to_camera(quads)  # (Q, 4, 3)
    z = cam[..., 2]
    ahead = (z >= cfg.near_m).all(1)
    crossing = ~ahead & (z >= cfg.near_m).any(1)
    ahead &= z.min(1) < cfg.far_m
    polys = []
    if ahead.any():
        px = camera.project(cam[ahead])  # (A, 4, 2)
        u, v = px[..., 0], px[..., 1]
        on = ~((u < 0).all(1) | (u >= cfg.width).all(1) | (v >= cfg.height).all(1))
        polys.extend(_fixed(px[on]))
    for quad in cam[crossing]:
        projected = project_polygon(camera, quad)
        if projected is not None:
            polys.append(_fixed(projected))
    if polys:
        cv2.fillPoly(frame, polys, colour, cv2.LINE_8, _SHIFT)


__all__ = ["VEHICLE_HEIGHT_M", "DashcamRenderer", "Snapshot"]
