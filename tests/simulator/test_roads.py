"""Roads: arc-length paths, lane offsets, traffic-light phases, intersections and turns."""

from __future__ import annotations

import numpy as np

from mcstn.simulator.roads import (
    LANE,
    CrossLight,
    Light,
    MainRoad,
    PedLight,
    Polyline,
    place_intersections,
    road_centreline,
    turn_path,
)


def _straight(length: float = 400.0) -> Polyline:
    """The x axis from 0 to ``length`` m (heading 0)."""
    return Polyline(np.stack([np.linspace(0.0, length, 9), np.zeros(9)], 1), step=1.0)


def test_path_arc_length_pose_offset_and_reverse_on_a_straight_line():
    path = _straight(100.0)
    assert np.isclose(path.length, 100.0)
    x, y, h = path.pose(37.5)
    assert np.allclose([x, y, h], [37.5, 0.0, 0.0])
    assert np.allclose(path.pose(150.0)[0], 100.0)  # clipped to the path
    left = path.offset(2.0)
    assert np.allclose(left.pts[:, 1], 2.0) and np.allclose(left.base_s[[0, -1]], [0.0, 100.0])
    back = left.reversed()
    assert np.allclose(back.pose(0.0), [100.0, 2.0, np.pi])
    assert np.isclose(back.s_of_base(30.0), 70.0)  # reference arc length 30 m is 70 m along it


def test_speed_limit_slows_for_a_curve_ahead():
    a = np.linspace(0.0, np.pi / 2, 60)
    arc = np.stack([20.0 * np.sin(a), 20.0 * (1 - np.cos(a))], 1) + [100.0, 0.0]
    pts = np.concatenate([np.stack([np.linspace(0, 99, 100), np.zeros(100)], 1), arc])
    path = Polyline(pts)
    v = path.speed_limit(20.0, a_lat=2.5, decel=2.0)
    v_arc = np.sqrt(2.5 * 20.0)  # lateral acceleration 2.5 m/s^2 on the R = 20 m arc
    assert np.isclose(v[0], 20.0)
    assert np.isclose(np.interp(100.0 + 31.4 / 2, path.s, v), v_arc, rtol=0.05)
    d = 100.0 - path.s[path.s < 60.0]  # distance to the arc
    assert np.all(v[path.s < 60.0] <= np.sqrt(v_arc**2 + 2 * 2.0 * d) + 0.5)  # braking before
    assert np.all(np.diff(v[path.s < 95.0]) <= 1e-9)  # never speeding up into it


def test_lights_cross_green_only_inside_main_red_and_walkers_inside_cross_green():
    light = Light(t0=3.0, period=40.0, red=20.0)
    t = np.arange(0.0, 120.0, 0.05)
    main_red = np.array([light.main_red(x) for x in t])
    cross_green = np.array([light.cross_green(x) for x in t])
    walk = np.array([not PedLight(light).main_red(x) for x in t])
    assert np.array_equal([not CrossLight(light).main_red(x) for x in t], cross_green)
    assert not np.any(cross_green & ~main_red)
    assert not np.any(walk & ~cross_green) and walk.any()
    assert np.isclose(main_red.mean(), 21.0 / 40.0, atol=0.01)


def test_main_road_lanes_and_stop_lines():
    centre = _straight()
    inters = [(150.0, Light(0.0, 40.0, 20.0)), (320.0, Light(5.0, 40.0, 20.0))]
    road = MainRoad(centre, inters)
    assert np.allclose(road.fwd_in.pts[:, 1], -LANE / 2)
    assert np.allclose(road.fwd_out.pts[:, 1], -1.5 * LANE)
    assert np.allclose(road.bwd_in.pts[:, 1], LANE / 2)
    assert np.isclose(road.bwd_out.pose(0.0)[2], np.pi)
    assert [s for s, _ in road.fwd_in.stops] == [136.0, 306.0]
    assert np.allclose([road.bwd_in.pose(s)[0] for s, _ in road.bwd_in.stops], [164.0, 334.0])
    assert road.away_from_intersections(100.0) and road.away_from_intersections(175.0)
    assert not road.away_from_intersections(140.0)
    assert not road.away_from_intersections(120.0, margin=5.0)


def test_centreline_curvature_and_intersection_spacing():
    rng = np.random.default_rng(2)
    centre = road_centreline(rng, 900.0)
    assert np.isclose(centre.length, 900.0, atol=1.0)
    assert np.max(np.abs(centre.kappa)) < 1 / 90.0 + 1e-3  # radius >= 90 m
    inters = place_intersections(rng, 200.0, 8.0, 30.0, 900.0)
    s = [si for si, _ in inters]
    assert s[0] >= 200.0 + 35.0 + 14.0 and s[-1] < 900.0 - 80.0
    assert np.all((np.diff(s) >= 180.0) & (np.diff(s) <= 320.0))
    first, light = inters[0]
    assert light.main_red((first - 14.0 - 200.0) / 8.0)  # the ego reaches the first one at red


def test_turn_paths_leave_the_main_road_at_right_angles():
    centre = _straight()
    road = MainRoad(centre, [(150.0, Light(0.0, 40.0, 20.0))])
    left = turn_path(True, centre, road.intersections, 100.0)
    right = turn_path(False, centre, road.intersections, 100.0)
    assert np.allclose(left.pose(0.0)[:2], [0.0, -LANE / 2])
    assert np.isclose(left.pose(left.length)[2], np.pi / 2, atol=1e-3)
    assert np.isclose(right.pose(right.length)[2], -np.pi / 2, atol=1e-3)
    assert [round(s, 6) for s, _ in left.stops] == [round(left.s_of_base(136.0 - 1e-6), 6)]
    assert turn_path(True, centre, road.intersections, 130.0) is None  # too close: no turn
