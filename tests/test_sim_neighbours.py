"""The neighbour search gives highway-env's answers, vehicle for vehicle (whole episodes:
tests/test_sim_fast.py)."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401
import pytest
from highway_env.road.lane import StraightLane
from highway_env.road.road import Road
from highway_env.vehicle.objects import Landmark

from envcomplex.sim.neighbours import neighbour_vehicles


def _lane_indices(road, vehicle):
    """Every lane a vehicle's IDM and MOBIL ask about: its own (given and implied), its
    side lanes, and one lane of the network it is not on."""
    yield None
    yield vehicle.lane_index
    yield from road.network.side_lanes(vehicle.lane_index)
    _from, to_dict = next(iter(road.network.graph.items()))
    yield (_from, next(iter(to_dict)), 0)


@pytest.mark.parametrize(
    ("env_id", "config"),
    [
        ("highway-fast-v0", {"vehicles_count": 40, "lanes_count": 4, "vehicles_density": 2}),
        ("highway-fast-v0", {"neighbour_vehicles_connected_lanes": True}),
        ("merge-v1", {}),  # a sine lane and an obstacle
        ("roundabout-v1", {}),  # arcs: highway-env's own search
        ("exit-v1", {"neighbour_vehicles_connected_lanes": True}),  # connected segments
    ],
)
def test_same_neighbours_as_highway_env(env_id, config):
    env = gym.make(env_id, config=config)
    env.reset(seed=3)
    asked = straight = 0
    for _ in range(6):
        road = env.unwrapped.road
        for vehicle in road.vehicles:
            for lane_index in _lane_indices(road, vehicle):
                want = Road.neighbour_vehicles(road, vehicle, lane_index)
                got = neighbour_vehicles(road, vehicle, lane_index)
                assert got[0] is want[0] and got[1] is want[1], (vehicle, lane_index)
                asked += 1
                lane = road.network.get_lane(lane_index or vehicle.lane_index)
                straight += type(lane) is StraightLane and (want[0] or want[1]) is not None
        _, _, terminated, truncated, _ = env.step(1)
        if terminated or truncated:
            env.reset()
    assert asked > 50
    if env_id != "roundabout-v1":
        assert straight > 0  # the fast path answered, with vehicles found


def test_ties_and_landmarks_go_as_in_highway_env():
    """Two vehicles at the same distance ahead and behind, and a landmark on the lane."""
    env = gym.make("highway-fast-v0", config={"vehicles_count": 6, "lanes_count": 1})
    env.reset(seed=0)
    road = env.unwrapped.road
    ego, *others = road.vehicles
    lane = road.network.get_lane(ego.lane_index)
    for k, v in enumerate(others[:4]):  # two at +20 m, two at -20 m, on the ego's lane
        v.position = lane.position(
            lane.local_coordinates(ego.position)[0] + (20 if k < 2 else -20), 0
        )
    road.objects.append(
        Landmark(road, lane.position(lane.local_coordinates(ego.position)[0] + 5, 0))
    )
    want = Road.neighbour_vehicles(road, ego)
    assert want[0] is others[1] and want[1] is others[2]  # highway-env's own tie rule
    got = neighbour_vehicles(road, ego)
    assert got[0] is want[0] and got[1] is want[1]
