"""A pinhole camera on the ego vehicle: world -> camera frame, near-plane clipping, projection.

Frames (highway-env's own): the world is the road plane ``(x, y)`` with ``z`` up; headings
turn from ``+x`` towards ``+y``, which highway-env's top-down view draws *downwards*, so
``+y`` is to the vehicle's right (the SAE convention: x forward, y right). The camera frame
is OpenCV's: ``X`` right, ``Y`` down, ``Z`` forward (optical axis, level with the road).

A point at distance ``Z`` projects to ``u = cx + f X / Z``, ``v = cy + f Y / Z``. Everything
is clipped to ``Z >= near_m`` before projection, so a box or a road patch that runs past the
camera is cut exactly at the near plane instead of wrapping around.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraConfig:
    """Intrinsics and mounting of the dashcam.

    Defaults follow BDD100K's dashcams: 16:9, focal about 1020 px at 1280 px width (a
    horizontal field of view of about 64 degrees), mounted 1.4 m above the road.
    """

    width: int = 640  # [px]
    height: int = 360  # [px]
    focal_at_1280: float = 1020.0  # [px] focal length at 1280 px width; scaled to ``width``
    mount_height_m: float = 1.4  # camera height above the road [m]
    mount_forward_m: float = 0.5  # camera ahead of the vehicle's centre [m] (the windscreen)
    near_m: float = 0.5  # near clipping plane [m]
    far_m: float = 400.0  # nothing farther is drawn [m]

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 16:
                raise ValueError(f"CameraConfig.{name} must be an int >= 16, got {value!r}")
        for name in ("focal_at_1280", "mount_height_m", "near_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"CameraConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if not self.far_m > self.near_m:
            raise ValueError(
                f"CameraConfig.far_m ({self.far_m}) must exceed near_m ({self.near_m})"
            )

    @property
    def focal_px(self) -> float:
        """Focal length at this resolution [px]."""
        return self.focal_at_1280 * self.width / 1280.0

    @property
    def horizon_v(self) -> float:
        """Image row of the horizon (the camera looks level) [px]."""
        return self.height / 2.0


class Camera:
    """A camera pose on the road and the maps it implies.

    Example:
        >>> cam = Camera(CameraConfig(), position=np.zeros(2), heading=0.0)
        >>> pts = cam.to_camera(np.array([[20.0, 0.0, 0.0]]))  # 20 m ahead, on the road
        >>> cam.project(pts).round(1).tolist()
        [[320.0, 216.6]]
    """

    def __init__(self, config: CameraConfig, position: np.ndarray, heading: float) -> None:
        self.config = config
        c, s = math.cos(heading), math.sin(heading)
        self.forward = np.array([c, s])
        self.right = np.array([-s, c])  # +y side of the vehicle (its right)
        self.origin = (
            np.asarray(position, dtype=np.float64)[:2] + config.mount_forward_m * self.forward
        )

    @classmethod
    def on_vehicle(cls, config: CameraConfig, vehicle: object) -> Camera:
        """The dashcam of a highway-env vehicle (its ``position`` and ``heading``)."""
        return cls(config, np.asarray(vehicle.position, dtype=np.float64), float(vehicle.heading))

    @classmethod
    def stacked(cls, cameras: list[Camera], counts: list[int]) -> Camera:
        """One camera of many poses: ``cameras[j]``'s pose for the next ``counts[j]`` groups
        of points. Its ``to_camera`` maps ``(sum(counts), K, 3)`` points, each group with
        its own camera's pose, in one go (the intrinsics are ``cameras[0]``'s)."""
        out = cls.__new__(cls)
        out.config = cameras[0].config
        for name in ("forward", "right", "origin"):
            poses = np.stack([getattr(c, name) for c in cameras])
            setattr(out, name, np.repeat(poses, counts, axis=0)[:, None, :])  # (M, 1, 2)
        return out

    def to_camera(self, world: np.ndarray) -> np.ndarray:
        """World points ``(..., 3)`` ``[x, y, z_up]`` [m] -> camera ``(..., 3)`` ``[X, Y, Z]``."""
        world = np.asarray(world, dtype=np.float64)
        d = world[..., :2] - self.origin
        out = np.empty(world.shape, dtype=np.float64)
        out[..., 0] = d[..., 0] * self.right[..., 0] + d[..., 1] * self.right[..., 1]
        out[..., 1] = self.config.mount_height_m - world[..., 2]
        out[..., 2] = d[..., 0] * self.forward[..., 0] + d[..., 1] * self.forward[..., 1]
        return out

    def ground_to_camera(self, ground: np.ndarray) -> np.ndarray:
        """Road-plane points ``(..., 2)`` [m] -> camera ``(..., 3)``."""
        ground = np.asarray(ground, dtype=np.float64)
        return self.to_camera(np.concatenate([ground, np.zeros(ground.shape[:-1] + (1,))], -1))

    def project(self, cam: np.ndarray) -> np.ndarray:
        """Camera points ``(..., 3)`` with ``Z > 0`` -> pixels ``(..., 2)`` ``[u, v]``."""
        f, cfg = self.config.focal_px, self.config
        z = cam[..., 2]
        return np.stack(
            [cfg.width / 2.0 + f * cam[..., 0] / z, cfg.horizon_v + f * cam[..., 1] / z], -1
        )


def clip_near(polygon: np.ndarray, near_m: float) -> np.ndarray:
    """Clip one polygon ``(N, 3)`` in camera coordinates to the half space ``Z >= near_m``.

    Sutherland-Hodgman against one plane, vectorised: each edge ``i -> i+1`` keeps its start
    when inside and adds the crossing point when it crosses. Works for non-convex polygons
    (what is kept is still one closed outline). Returns ``(M, 3)``; ``M`` is 0 when the
    polygon lies wholly behind the plane.

    Example:
        >>> quad = np.array([[0, 0, -1], [1, 0, -1], [1, 0, 3], [0, 0, 3]], float)
        >>> clip_near(quad, 1.0)[:, 2].tolist()
        [1.0, 3.0, 3.0, 1.0]
    """
    polygon = np.asarray(polygon, dtype=np.float64)
    z = polygon[:, 2]
    inside = z >= near_m
    if inside.all():
        return polygon
    if not inside.any():
        return polygon[:0]
    nxt = np.roll(polygon, -1, axis=0)
    z_next = nxt[:, 2]
    crosses = inside != (z_next >= near_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(crosses, (near_m - z) / (z_next - z), 0.0)
    crossing = polygon + t[:, None] * (nxt - polygon)
    crossing[:, 2] = near_m
    both = np.stack([polygon, crossing], 1)  # (N, 2, 3): start, then crossing point
    keep = np.stack([inside, crosses], 1)  # (N, 2)
    return both[keep]


def project_polygon(camera: Camera, polygon_cam: np.ndarray) -> np.ndarray | None:
    """Clip a camera-frame polygon at the near plane and project it; ``None`` if nothing is left.

    The result is ``(M, 2)`` float64 pixels, possibly far outside the image (OpenCV clips).
    """
    clipped = clip_near(polygon_cam, camera.config.near_m)
    if len(clipped) < 3:
        return None
    return camera.project(clipped)


def parse_frame_size(text: str) -> tuple[int, int]:
    """``"640x360"`` -> ``(640, 360)``; an ``argparse`` type (its error names the text)."""
    import argparse

    w, _, h = text.lower().partition("x")
    try:
        return int(w), int(h)
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WxH, like 640x360, got {text!r}") from None


__all__ = ["Camera", "CameraConfig", "clip_near", "parse_frame_size", "project_polygon"]
