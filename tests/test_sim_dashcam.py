"""DashcamRenderer and the oracle: frames, conditions, projected boxes, occlusion, curved roads."""

from __future__ import annotations

import types

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import pytest
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Obstacle

from envcomplex.detection import NoneDetector, SceneDetector, make_detector
from envcomplex.sim import DashcamRenderer
from envcomplex.sim.detectors.oracle import OracleDetector

F, CY, H_CAM, FWD = 510.0, 180.0, 1.4, 0.5


def _empty_highway():
    env = gym.make("highway-fast-v0", config={"vehicles_count": 0, "lanes_count": 4})
    env.reset(seed=0)
    return env


def _add(env, dx, dy, cls=Vehicle):
    base = env.unwrapped
    pos = base.vehicle.position + np.array([dx, dy])
    obj = cls(base.road, pos, 0.0, 20.0) if cls is Vehicle else cls(base.road, pos, 0.0)
    (base.road.vehicles if cls is Vehicle else base.road.objects).append(obj)
    return obj


def test_frame_shape_and_conditions_differ():
    env = gym.make("highway-fast-v0")
    env.reset(seed=1)
    frames = {
        c: DashcamRenderer(320, 180, condition=c).render(env) for c in ("day", "night", "rain")
    }
    for f in frames.values():
        assert f.shape == (180, 320, 3) and f.dtype == np.uint8
    assert frames["night"].mean() < 0.4 * frames["day"].mean()
    lower = slice(100, 180)  # the road: rain lowers its contrast
    assert frames["rain"][lower].std() < frames["day"][lower].std()


@pytest.mark.parametrize("condition", ["night", "rain"])
def test_a_smaller_frame_looks_like_the_larger_one_shrunk(condition):
    """Noise, streaks and blur scale with the width: a frame drawn at 320x180 is close to
    the 640x360 frame shrunk (unscaled, the night's noise alone put them 18 grey levels
    apart on average, rain 9)."""
    import cv2

    env = gym.make("highway-fast-v0")
    env.reset(seed=3)
    big = DashcamRenderer(640, 360, condition=condition).render(env)
    small = DashcamRenderer(320, 180, condition=condition).render(env)
    shrunk = cv2.resize(big, (320, 180), interpolation=cv2.INTER_AREA)
    gap = np.abs(shrunk.astype(np.float64) - small).mean()
    assert gap < {"night": 14.0, "rain": 7.5}[condition]

    def grain(img):  # high-pass std of the sky: the sensor noise
        img = img.astype(np.float64)
        return (img - cv2.blur(img, (5, 5)))[5:40, 20:300].std()

    assert grain(small) == pytest.approx(grain(shrunk), rel=0.2)


@pytest.mark.parametrize("env_id", ["highway-fast-v0", "roundabout-v0"])
def test_boxes_for_another_frame_size_are_that_renderer_s(env_id):
    """A 320x180 frame's objects given at 640x360 equal the 640x360 renderer's, exactly."""
    env = gym.make(env_id)
    env.reset(seed=2)
    env.action_space.seed(2)
    small, big = DashcamRenderer(320, 180), DashcamRenderer(640, 360)
    n_boxes = 0
    for _ in range(6):
        env.step(env.action_space.sample())
        frame, det = small.render_with_objects(env, objects_size=(640, 360))
        want = big.visible_objects(env)
        assert frame.shape == (180, 320, 3)
        np.testing.assert_array_equal(det.boxes, want.boxes)
        assert det.categories == want.categories
        n_boxes += len(det)
    assert n_boxes > 0
    with pytest.raises(ValueError, match="objects_size"):
        small.render_with_objects(env, objects_size=(640, 480))


def test_snapshots_detected_together_give_each_state_s_boxes():
    """``visible_objects_of`` several snapshots equals ``visible_objects`` of each state as it
    was when its snapshot was taken, including a state with nothing in view."""
    env = gym.make("highway-fast-v0")
    env.reset(seed=4)
    env.action_space.seed(4)
    renderer = DashcamRenderer()
    snapshots, want = [], []
    for _ in range(5):
        env.step(env.action_space.sample())
        snapshots.append(renderer.snapshot(env))
        want.append(renderer.visible_objects(env))
    empty = _empty_highway()
    snapshots.insert(2, renderer.snapshot(empty))
    want.insert(2, renderer.visible_objects(empty))
    got = renderer.visible_objects_of(snapshots)
    assert len(got) == 6 and len(got[2]) == 0 and sum(len(d) for d in got) > 5
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g.boxes, w.boxes)
        assert g.categories == w.categories
    assert renderer.visible_objects_of([]) == []
    with pytest.raises(ValueError, match="snapshot 0 was taken by a renderer of another camera"):
        renderer.visible_objects_of([DashcamRenderer(320, 180).snapshot(env)])


def test_box_of_a_vehicle_ahead_is_its_projection():
    env = _empty_highway()
    _add(env, 20.0, 0.0)
    det = DashcamRenderer().visible_objects(env)
    assert det.categories == ["car"] and det.scores.tolist() == [1.0]
    z = 20.0 - 2.5 - FWD  # the rear face
    expected = [
        320 - F * 1.0 / z,
        CY + F * (H_CAM - 1.5) / z,
        320 + F * 1.0 / z,
        CY + F * H_CAM / z,
    ]
    np.testing.assert_allclose(det.boxes[0], expected, atol=1.5)


def test_vehicle_to_the_right_appears_right_and_obstacles_are_named():
    env = _empty_highway()
    _add(env, 30.0, 4.0)
    _add(env, 40.0, -4.0, cls=Obstacle)
    det = DashcamRenderer().visible_objects(env)
    by_cat = dict(zip(det.categories, det.boxes))
    assert set(by_cat) == {"car", "obstacle"}
    assert by_cat["car"][0] > 320 and by_cat["obstacle"][2] < 320


def test_occlusion_full_and_partial():
    env = _empty_highway()
    _add(env, 15.0, 0.0)  # near, in front
    _add(env, 40.0, 0.0)  # straight behind it: hidden
    _add(env, 40.0, 3.0)  # behind, shifted right: partly visible
    det = DashcamRenderer().visible_objects(env)
    assert len(det) == 2
    near, partial = det.boxes[np.argsort(-(det.boxes[:, 3] - det.boxes[:, 1]))]
    z = 40.0 - 2.5 - FWD
    full_left = 320 + F * (3.0 - 1.0) / z
    full_right = 320 + F * (3.0 + 1.0) / z
    assert partial[2] == pytest.approx(full_right, abs=1.5)
    assert partial[0] > full_left + 2  # its left part hides behind the near car
    assert partial[0] == pytest.approx(near[2], abs=1.5)


def test_objects_behind_or_outside_the_frame_are_not_reported():
    env = _empty_highway()
    _add(env, -20.0, 0.0)  # behind the ego
    _add(env, 3.0, 12.0)  # beside, outside the field of view
    assert len(DashcamRenderer().visible_objects(env)) == 0


def test_min_box_px_drops_far_objects():
    env = _empty_highway()
    _add(env, 350.0, 0.0)
    assert len(DashcamRenderer(min_box_px=1).visible_objects(env)) == 1
    assert len(DashcamRenderer(min_box_px=4).visible_objects(env)) == 0
    assert DashcamRenderer().min_box_px == 4.0  # at 640 px width, scaled with it
    assert DashcamRenderer(320, 180).min_box_px == 2.0


def test_drawn_vehicle_covers_its_box():
    env = _empty_highway()
    _add(env, 20.0, 0.0)
    r = DashcamRenderer(condition="day")
    frame, det = r.render_with_objects(env)
    x1, y1, x2, y2 = det.boxes[0].astype(int)
    empty = DashcamRenderer(condition="day").render(_empty_highway())
    inside = np.abs(
        frame[y1 + 2 : y2 - 2, x1 + 2 : x2 - 2].astype(int)
        - empty[y1 + 2 : y2 - 2, x1 + 2 : x2 - 2]
    ).sum(2)
    assert (inside > 30).mean() > 0.9  # the box is painted over the road and sky


@pytest.mark.parametrize("env_id", ["merge-v0", "roundabout-v0"])
def test_curved_roads_are_drawn(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    r = DashcamRenderer(condition="day")
    frame = r.render(env)
    ground = frame[200:]
    road = np.all(np.abs(ground.astype(int) - 105) <= 8, axis=2)  # the asphalt grey
    assert road.mean() > 0.2
    det = r.visible_objects(env)
    assert set(det.categories) <= {"car", "obstacle"}


def test_oracle_reads_the_env_not_pixels():
    env = gym.make("highway-fast-v0")
    env.reset(seed=4)
    oracle = make_detector("oracle")
    assert isinstance(oracle, OracleDetector) and oracle.needs_pixels is False
    assert isinstance(oracle, SceneDetector) and not isinstance(NoneDetector(), SceneDetector)
    ref = DashcamRenderer().visible_objects(env)
    got = oracle.detect_env(env)
    np.testing.assert_array_equal(got.boxes, ref.boxes)
    with pytest.raises(TypeError, match="detect_env"):
        oracle.detect([np.zeros((360, 640, 3), np.uint8)])


def test_bad_arguments():
    with pytest.raises(ValueError, match="fog"):
        DashcamRenderer(condition="fog")
    with pytest.raises(ValueError, match="min_box_px"):
        DashcamRenderer(min_box_px=-1)
    r = DashcamRenderer()
    with pytest.raises(ValueError, match="snow"):
        r.condition = "snow"
    with pytest.raises(RuntimeError, match="reset"):
        r.render(types.SimpleNamespace(road=None, vehicle=None))


def test_landmarks_are_not_traffic():
    from highway_env.vehicle.objects import Landmark

    env = _empty_highway()
    base = env.unwrapped
    base.road.objects.append(Landmark(base.road, base.vehicle.position + np.array([20.0, 0.0])))
    assert len(DashcamRenderer().visible_objects(env)) == 0


def test_cached_layers_and_road_geometry_draw_what_a_fresh_renderer_draws():
    env = gym.make("highway-fast-v0")
    reused = DashcamRenderer(320, 180, condition="day")
    for seed, condition in [(1, "night"), (2, "day"), (3, "night"), (4, "rain")]:
        env.reset(seed=seed)  # a new road network each time, of the same layout
        reused.condition = condition
        fresh = DashcamRenderer(320, 180, condition=condition)
        fresh._rng = reused._rng = np.random.default_rng(seed)  # the same noise draws
        want = fresh.render(env)
        reused._rng = np.random.default_rng(seed)
        np.testing.assert_array_equal(reused.render(env), want)
    assert len(reused._geometries) == 1  # one layout, built once
    other = gym.make("highway-fast-v0", config={"lanes_count": 2})
    other.reset(seed=0)
    reused.render(other)
    assert len(reused._geometries) == 2  # a different layout is not mistaken for it
