"""Tests of envcomplex.sim.drive: crash cut, scripted stops, bad settings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envcomplex.sim.drive import DriveConfig, drive, make_env


def test_crash_cuts_the_clip_at_a_segment_end() -> None:
    """A crash ends the drive; the clip ends at the first segment end 1 s after it."""
    config = DriveConfig(seconds=40, ego="random", seed=0)
    result = drive(config, env=_crashing_env(config))
    assert result.end_reason == "crash"
    assert result.duration_s == 4 * math.ceil((result.crash_s + 1.0) / 4)
    assert result.duration_s < 40
    assert len(result.track.t_s) == round(result.duration_s * 15) + 1
    segments = result.segments()
    assert len(segments) == round(result.duration_s / 4)
    # crashed from the segment holding the crash on (the wreck stays in view), not before
    assert [s.crashed for s in segments] == [s.end_s >= result.crash_s for s in segments]
    assert segments[-1].crashed


def _crashing_env(config: DriveConfig):
    """highway-fast-v0 with a stopped obstacle 15 m ahead of the ego: too close to stop."""
    env = make_env(config.env_id, config.sim_hz, config.seconds)
    original = env.env.reset

    def reset(**kwargs):
        from highway_env.vehicle.objects import Obstacle

        obs, info = original(**kwargs)
        base = env.unwrapped
        ego = base.vehicle
        lane = base.road.network.get_lane(ego.lane_index)
        s, _ = lane.local_coordinates(ego.position)
        base.road.objects.append(Obstacle(base.road, lane.position(s + 15.0, 0.0)))
        return obs, info

    env.env.reset = reset
    return env


def test_a_scripted_stop_gives_standing_segments() -> None:
    """Seed 26 scripts a stop at 2.4 s (acted on at 3 s) held for 8.1 s: the car brakes at
    -3 m/s², stands for the hold, and the segments it stands through are ``driving = 0``."""
    result = drive(DriveConfig(seconds=24, ego="scripted", seed=26))
    assert result.events[0][1] == "stop"
    t, v = result.track.t_s, result.track.speed_mps
    still = t[v < 0.05]
    assert still[-1] - still[0] == pytest.approx(8.1, abs=0.3)  # the hold [s]
    moving = (t[1:] > 3.2) & (t[1:] < still[0] - 0.2)
    assert np.median(result.track.dynamics[moving, 0]) == pytest.approx(-3.0, abs=0.3)  # m/s²
    for seg in result.segments():
        inside = still[0] <= seg.start_s and seg.end_s <= still[-1]
        outside = seg.end_s <= still[0] - 2 or seg.start_s >= still[-1] + 2
        if inside:
            assert seg.driving == 0, seg
        elif outside:
            assert seg.driving == 1, seg
    assert any(seg.driving == 0 for seg in result.segments())


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="ego"):
        DriveConfig(ego="robot")
    with pytest.raises(ValueError, match="sim_hz"):
        DriveConfig(sim_hz=0)
    with pytest.raises(ValueError, match="segment_s"):
        DriveConfig(seconds=2)
