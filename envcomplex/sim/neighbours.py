"""highway-env's neighbour search, with the same answers bit for bit, a few times faster.

Every IDM and MOBIL decision of every vehicle asks ``road.neighbour_vehicles(vehicle,
lane)``: the nearest vehicle ahead of and behind it on a lane. highway-env projects each
other vehicle on the lane with numpy calls on 2-vectors, so a simulation step costs the
square of the traffic in small numpy calls, and on ``ComplexityHighway-v0`` the search is
about a third of a step. :func:`neighbour_vehicles` runs the same loop on Python floats.

It is exact, not close: Python floats are IEEE doubles like numpy's float64, a straight
lane's projection is the same two products and a sum (``np.dot`` of two 2-vectors rounds
that way; a matrix product would not), the on-lane test and the order of the search are
the same, and so ties go to the same vehicle. An env with it drives exactly as one without
(``tests/test_sim_fast.py`` checks whole episodes bit for bit). A search over any lane
that is not a :class:`~highway_env.road.lane.StraightLane` (the merge's sine lane, the
roundabout's arcs) is left to highway-env's own code.

:func:`speed_up` puts it on one road object; :class:`envcomplex.sim.fast.FastSimulation`
does so on every reset of an env.
"""

from __future__ import annotations

import functools
import types
from typing import Any

from highway_env.road.lane import StraightLane
from highway_env.road.road import Road
from highway_env.vehicle.objects import Landmark


def _search_lanes(road: Any, lane: Any, lane_index: tuple) -> list[tuple[Any, float]]:
    """The lanes highway-env searches, in its order, each with its longitudinal offset."""
    lanes_offsets: list[tuple[Any, float]] = [(lane, 0)]
    if road.neighbour_vehicles_connected_lanes:
        _from, _to, _id = lane_index
        for next_lanes in road.network.graph.get(_to, {}).values():
            if _id < len(next_lanes):
                lanes_offsets.append((next_lanes[_id], lane.length))
            elif next_lanes:
                lanes_offsets.append((next_lanes[0], lane.length))
        for to_dict in road.network.graph.values():
            if _from in to_dict:
                prev_lanes = to_dict[_from]
                if _id < len(prev_lanes):
                    prev_lane = prev_lanes[_id]
                elif prev_lanes:
                    prev_lane = prev_lanes[0]
                else:
                    continue
                lanes_offsets.append((prev_lane, -prev_lane.length))
    return lanes_offsets


def _frame(lane: Any, offset: float) -> tuple[float, ...]:
    """A straight lane's projection and on-lane test as Python floats (IEEE doubles, the
    same numbers numpy's float64 gives): its start, direction and lateral direction, half
    its width with highway-env's 1 m search margin, the longitudinal bounds and the offset."""
    start, direction, lateral = lane.start, lane.direction, lane.direction_lateral
    bounds = (-lane.VEHICLE_LENGTH, float(lane.length + lane.VEHICLE_LENGTH))
    return (*start.tolist(), *direction.tolist(), *lateral.tolist(), lane.width / 2 + 1,
            *bounds, offset)  # fmt: skip


@functools.cache
def _is_landmark(cls: type) -> bool:
    """``isinstance(v, Landmark)`` by ``type(v)``, remembered (an ABC's isinstance is slow)."""
    return issubclass(cls, Landmark)


def neighbour_vehicles(road: Any, vehicle: Any, lane_index: tuple | None = None):
    """``Road.neighbour_vehicles(road, vehicle, lane_index)`` in plain float arithmetic:
    the vehicle ahead of ``vehicle`` on the lane and the one behind (either None)."""
    lane_index = lane_index or vehicle.lane_index
    if not lane_index:
        return None, None
    lane = road.network.get_lane(lane_index)
    lanes_offsets = _search_lanes(road, lane, lane_index)
    if any(type(search_lane) is not StraightLane for search_lane, _ in lanes_offsets):
        return Road.neighbour_vehicles(road, vehicle, lane_index)
    frames = [_frame(search_lane, offset) for search_lane, offset in lanes_offsets]
    x0, y0, d0, d1 = frames[0][:4]
    x, y = vehicle.position.tolist()
    s = (x - x0) * d0 + (y - y0) * d1
    s_front = s_rear = None
    v_front = v_rear = None
    for v in road.vehicles + road.objects:
        if v is vehicle or _is_landmark(type(v)):
            continue
        x, y = v.position.tolist()
        for x0, y0, d0, d1, l0, l1, margin, lo, hi, offset in frames:
            dx, dy = x - x0, y - y0
            s_v = dx * d0 + dy * d1
            if not (abs(dx * l0 + dy * l1) <= margin and lo <= s_v < hi):
                continue
            s_v += offset
            if s <= s_v and (s_front is None or s_v <= s_front):
                s_front, v_front = s_v, v
            if s_v < s and (s_rear is None or s_v > s_rear):
                s_rear, v_rear = s_v, v
            break  # matched on this lane, as highway-env stops there
    return v_front, v_rear


def speed_up(road: Any) -> None:
    """Make ``road`` (this object only) search its neighbours with :func:`neighbour_vehicles`."""
    road.neighbour_vehicles = types.MethodType(neighbour_vehicles, road)


__all__ = ["neighbour_vehicles", "speed_up"]
