"""The pinhole camera: projection of known points and near-plane clipping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envcomplex.sim.camera import Camera, CameraConfig, clip_near, project_polygon


def test_defaults_follow_bdd():
    cfg = CameraConfig()
    assert (cfg.width, cfg.height) == (640, 360)
    assert cfg.focal_px == pytest.approx(510.0)
    assert math.degrees(2 * math.atan(640 / 2 / cfg.focal_px)) == pytest.approx(64.2, abs=0.1)


def test_projection_of_known_points():
    cfg = CameraConfig()
    cam = Camera(cfg, position=np.array([10.0, 4.0]), heading=0.0)
    z = 20.0 - cfg.mount_forward_m
    pts = cam.to_camera(np.array([[30.0, 4.0, 0.0], [30.0, 6.0, 0.0], [30.0, 4.0, 1.4]]))
    np.testing.assert_allclose(pts[0], [0.0, 1.4, z])
    px = cam.project(pts)
    np.testing.assert_allclose(px[0], [320.0, 180.0 + 510.0 * 1.4 / z])
    assert px[1, 0] == pytest.approx(320.0 + 510.0 * 2.0 / z)  # +y is to the right
    assert px[2, 1] == pytest.approx(180.0)  # camera height: on the horizon


def test_heading_rotates_the_view():
    cam = Camera(CameraConfig(), position=np.zeros(2), heading=math.pi / 2)  # facing +y
    pts = cam.to_camera(np.array([[0.0, 10.0, 0.0], [-3.0, 10.0, 0.0]]))
    assert pts[0, 0] == pytest.approx(0.0) and pts[0, 2] > 0
    assert pts[1, 0] > 0  # -x is to the right of a vehicle facing +y


def test_a_stacked_camera_maps_each_group_with_its_own_pose():
    cfg = CameraConfig()
    cams = [Camera(cfg, np.array([10.0, 4.0]), 0.3), Camera(cfg, np.array([-2.0, 7.0]), -1.2)]
    pts = np.random.default_rng(0).normal(0, 20, (5, 8, 3))  # groups 0-1: cams[0], 2-4: cams[1]
    got = Camera.stacked(cams, [2, 3]).to_camera(pts)
    np.testing.assert_array_equal(got[:2], cams[0].to_camera(pts[:2]))
    np.testing.assert_array_equal(got[2:], cams[1].to_camera(pts[2:]))


def test_clip_near_cuts_at_the_plane():
    quad = np.array([[-1, 1, -5], [1, 1, -5], [1, 1, 10], [-1, 1, 10]], dtype=float)
    out = clip_near(quad, 0.5)
    assert len(out) == 4 and out[:, 2].min() == pytest.approx(0.5)
    np.testing.assert_allclose(sorted(out[:, 2]), [0.5, 0.5, 10, 10])
    assert len(clip_near(quad - [0, 0, 20], 0.5)) == 0
    np.testing.assert_array_equal(clip_near(quad + [0, 0, 10], 0.5), quad + [0, 0, 10])


def test_clip_near_triangle_with_one_vertex_behind():
    tri = np.array([[0, 0, 2], [1, 0, 2], [0.5, 0, -2]], dtype=float)
    out = clip_near(tri, 1.0)
    assert len(out) == 4  # a triangle cut by a plane through two edges is a quad
    assert (out[:, 2] >= 1.0 - 1e-12).all()


def test_project_polygon_none_when_behind():
    cam = Camera(CameraConfig(), np.zeros(2), 0.0)
    assert project_polygon(cam, np.array([[0, 0, -3], [1, 0, -3], [1, 0, -2]], float)) is None


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"width": 8}, "width"),
        ({"height": 360.0}, "height"),
        ({"near_m": 0}, "near_m"),
        ({"far_m": 0.1}, "far_m"),
    ],
)
def test_bad_config(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CameraConfig(**kwargs)
