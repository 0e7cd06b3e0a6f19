"""Scene generation: a curved main road with cross roads and traffic lights (:mod:`.roads`),
buildings, poles, trees and bushes along it (:mod:`.scenery`), parked vehicles, lane-following
traffic with car-following, braking at red lights and turns, pedestrians on sidewalks and
crosswalks, cyclists (:mod:`.traffic`), and a moving ego vehicle carrying the LiDAR
(:mod:`.ego`). :func:`generate_scene` calls them in a fixed order, so a seed gives one scene.

World frame: x, y on the ground plane (metres), z up (ground height field around z = 0).
Frames are 10 Hz (``DT`` = 0.1 s). A :class:`Scene` (:mod:`.scene`) gives, per frame, the
sensor pose and the objects' boxes and primitives in the sensor (velodyne) frame; replayed
scenes come from :func:`scene_from_labels` (:mod:`.replay`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcstn.simulator.ego import ego_plan, ego_poses
from mcstn.simulator.replay import scene_from_labels
from mcstn.simulator.roads import (
    LANE,
    ROAD_HALF,
    CrossLight,
    Light,
    MainRoad,
    PedLight,
    Polyline,
    bezier,
    place_intersections,
    road_centreline,
    turn_path,
)
from mcstn.simulator.scene import (
    DT,
    ROAD_BELOW,
    Agent,
    Scene,
    agent_style,
    below_labels,
    scene_from_boxes,
)
from mcstn.simulator.scenery import (
    cross_scenery,
    patchy_albedo,
    random_ground,
    roadside_scenery,
)
from mcstn.simulator.shapes import CLASSES, PartList, sample_size
from mcstn.simulator.traffic import Plan, PlanBook, poisson_times, remove_overlaps, simulate

__all__ = [
    "DT",
    "Agent",
    "Polyline",
    "Scene",
    "WorldSettings",
    "generate_scene",
    "scene_from_boxes",
    "scene_from_labels",
]


PARKING = ("spaced", "rows")


@dataclass
class WorldSettings:
    """Knobs of the generator (densities are per 100 m of road and side unless noted).

    ``parking``: ``"spaced"`` parks single vehicles 5-40 m apart (``parked_per_100m``);
    ``"rows"`` parks them in kerbside rows, bumper gaps of 0.4-2.5 m broken by driveways and
    empty stretches, so that neighbours hide each other's ends, as on real city streets.
    ``road_below``: range (m) of the road's depth below the label boxes' bottoms (negative:
    above), drawn per scene (:func:`~mcstn.simulator.scene.below_labels`). ``ego_speed``:
    range (m/s) of the ego's cruise speed, drawn per scene (the vehicles near it follow).
    ``oncoming_per_s`` / ``behind_per_s``: through traffic entering per second, oncoming and
    overtaking the ego. ``passing_speed``: the least speed (m/s) of the overtaking traffic,
    times U(1, 1.25) (0: only 1.2-1.5 times the ego's speed, so a creeping ego is overtaken at
    a creep; set, as in a town, parked cars get passed close by at town speed)."""

    sensor_height: float = 1.73
    parking: str = "spaced"
    parked_per_100m: float = 3.0
    walkers_per_100m: float = 2.5
    trees_per_100m: float = 5.0
    oncoming_per_s: float = 0.18
    behind_per_s: float = 0.06
    cross_per_s: float = 0.15
    cyclists_near: tuple[int, int] = (1, 3)
    vehicles_near: tuple[int, int] = (4, 8)
    crossers: tuple[int, int] = (3, 7)
    van_fraction: float = 0.18
    road_below: tuple[float, float] = ROAD_BELOW
    ego_speed: tuple[float, float] = (6.0, 11.0)
    passing_speed: float = 0.0

    def __post_init__(self) -> None:
        if self.parking not in PARKING:
            raise ValueError(f"parking must be one of {PARKING}, got {self.parking!r}")
        lo, hi = self.road_below
        if not -0.5 <= lo <= hi <= 0.5:
            raise ValueError(
                f"road_below must be (lo, hi) m with -0.5 <= lo <= hi <= 0.5, got {self.road_below}"
            )
        lo, hi = self.ego_speed
        if not 0.1 <= lo <= hi <= 30.0:
            raise ValueError(
                f"ego_speed must be (lo, hi) m/s with 0.1 <= lo <= hi <= 30, got {self.ego_speed}"
            )
        if not 0.0 <= self.passing_speed <= 30.0:
            raise ValueError(f"passing_speed must be 0-30 m/s, got {self.passing_speed}")
        if not (0.0 <= self.oncoming_per_s <= 5.0 and 0.0 <= self.behind_per_s <= 5.0):
            raise ValueError(
                "oncoming_per_s and behind_per_s must be 0-5 vehicles a second, got "
                f"{self.oncoming_per_s}, {self.behind_per_s}"
            )


def generate_scene(
    rng: np.random.Generator,
    n_frames: int,
    classes=CLASSES,
    settings: WorldSettings | None = None,
) -> Scene:
    """Generate one scene of ``n_frames`` 10 Hz frames with objects of ``classes``. The steps
    below draw from ``rng`` in a fixed order: reordering them changes every scene of a seed
    (``tests/simulator/test_scene_digest.py`` pins them)."""
    cfg = settings or WorldSettings()
    classes = tuple(classes)
    duration = n_frames * DT
    s_ego0 = 200.0  # the ego's start, base arc length (m)
    length = s_ego0 + 14.0 * duration + 300.0
    centre = road_centreline(rng, length)
    ground = random_ground(rng)
    v_ego = float(rng.uniform(*cfg.ego_speed))
    road = MainRoad(centre, place_intersections(rng, s_ego0, v_ego, duration, length))
    book = PlanBook(rng, classes, cfg.van_fraction)
    book.plans.append(ego_plan(rng, road.fwd_in, s_ego0, v_ego, duration))
    _near_vehicles(book, road, s_ego0, v_ego, cfg)
    if "Cyclist" in classes:
        _cyclists(book, road, s_ego0, duration, cfg)
    _through_traffic(book, road, v_ego, duration, cfg)
    for si, light in road.intersections:
        _cross_traffic(book, centre, si, light, duration, cfg)
        if "Pedestrian" in classes:
            _crossers(book, centre, si, light, cfg)
    span = (s_ego0 - 150.0, min(length - 10.0, s_ego0 + 11.0 * duration + 150.0))
    is_free = road.away_from_intersections
    static = PartList()
    for side in (-1.0, 1.0):
        if book.vehicle_classes:
            _parked_vehicles(book, centre, side, span, is_free, cfg)
        if "Pedestrian" in classes:
            _walkers(book, centre, side, span, is_free, duration, cfg)
        roadside_scenery(static, centre, side, span, is_free, ground, rng, cfg.trees_per_100m)
    for si, _ in road.intersections:
        cross_scenery(static, centre, si, ground, rng)
    agents = remove_overlaps(simulate(book.plans, n_frames, ground, rng))
    ego = ego_poses(agents.pop(0), ground, cfg.sensor_height)
    albedo = patchy_albedo(ground, rng)
    return Scene(
        n_frames,
        below_labels(ground, rng, cfg.road_below),
        static.build(-1),
        agents,
        ego,
        albedo,
        {"intersections": len(road.intersections)},
    )


def _near_vehicles(
    book: PlanBook, road: MainRoad, s_ego0: float, v_ego: float, cfg: WorldSettings
) -> None:
    """Vehicles near the ego, same direction, at least one van (they stay close for many
    frames); a quarter of them turn at the next intersection."""
    rng = book.rng
    cls_list = []
    if book.vehicle_classes:
        cls_list += [
            book.vehicle_cls() for _ in range(int(rng.integers(*cfg.vehicles_near, endpoint=True)))
        ]
        if "Van" in book.vehicle_classes and "Van" not in cls_list:
            cls_list[int(rng.integers(len(cls_list)))] = "Van"
    fwd_in, fwd_out = road.fwd_in, road.fwd_out
    used: list[tuple[Polyline, float]] = [(fwd_in, s_ego0)]
    for cls in cls_list:
        for _ in range(20):
            path = fwd_in if rng.random() < 0.5 else fwd_out
            base = s_ego0 + rng.uniform(-30, 70)
            if all(abs(base - s) > 11 or p is not path for p, s in used):
                used.append((path, base))
                turn = (
                    turn_path(path is fwd_in, road.centre, road.intersections, base)
                    if rng.random() < 0.25
                    else None
                )
                lane = turn or path
                book.add(
                    cls, lane, lane.s_of_base(base), 0.0, v_ego * rng.uniform(0.8, 1.25), "near"
                )
                break


def _cyclists(
    book: PlanBook, road: MainRoad, s_ego0: float, duration: float, cfg: WorldSettings
) -> None:
    """Cyclists near the ego on the right edge, same direction; some on the far side."""
    rng, centre, inters = book.rng, road.centre, road.intersections
    edge = centre.offset(-ROAD_HALF + 0.7)
    edge.stops = [(edge.s_of_base(si - 13.0), lt) for si, lt in inters]
    edge_b = centre.offset(ROAD_HALF - 0.7).reversed()
    edge_b.stops = [(edge_b.s_of_base(si + 13.0), lt) for si, lt in inters]
    for _ in range(int(rng.integers(*cfg.cyclists_near, endpoint=True))):
        base = s_ego0 + rng.uniform(10, 60)
        book.add("Cyclist", edge, edge.s_of_base(base), 0.0, rng.uniform(4.0, 7.0), "near")
    for t in poisson_times(rng, 0.03, duration):
        book.add("Cyclist", edge_b, 110.0, t, rng.uniform(3.5, 6.5), "oncoming", relative=True)


def _through_traffic(
    book: PlanBook, road: MainRoad, v_ego: float, duration: float, cfg: WorldSettings
) -> None:
    """Oncoming and following traffic, entering from beyond the range."""
    rng = book.rng
    for t in poisson_times(rng, cfg.oncoming_per_s, duration, start=-8.0):
        cls = book.vehicle_cls()
        if cls:
            path = road.bwd_in if rng.random() < 0.6 else road.bwd_out
            book.add(
                cls,
                path,
                125.0 + min(t, 0.0) * 10.0,
                max(t, 0.0),
                rng.uniform(8, 14),
                "oncoming",
                True,
            )
    for t in poisson_times(rng, cfg.behind_per_s, duration):
        cls = book.vehicle_cls()
        if cls:
            gain = rng.uniform(1.2, 1.5)  # one draw either way: the default scenes stay
            speed = max(v_ego * gain, cfg.passing_speed * gain / 1.2)
            book.add(cls, road.fwd_out, -90.0, t, speed, "behind", True)


def _cross_traffic(
    book: PlanBook, centre: Polyline, si: float, light: Light, duration: float, cfg: WorldSettings
) -> None:
    """Vehicles on both lanes of the cross road at base arc length ``si`` (m)."""
    rng = book.rng
    cx, cy, ch = centre.pose(si)
    c_pt = np.array([cx, cy])
    n_dir = np.array([-np.sin(ch), np.cos(ch)])
    for sign in (1.0, -1.0):
        u = sign * n_dir
        left = np.array([-u[1], u[0]])
        a = np.linspace(-150, 150, 301)[:, None]
        path = Polyline(c_pt + a * u - (LANE / 2) * left)
        path.stops = [(150.0 - ROAD_HALF - 6.0, CrossLight(light))]
        for t in poisson_times(rng, cfg.cross_per_s / 2, duration, start=-5.0):
            cls = book.vehicle_cls()
            if cls:
                book.add(cls, path, max(0.0, -t) * 10.0, max(t, 0.0), rng.uniform(7, 12), "cross")


def _crossers(
    book: PlanBook, centre: Polyline, si: float, light: Light, cfg: WorldSettings
) -> None:
    """Pedestrians waiting at the crosswalk 11 m before the intersection at ``si`` (m),
    crossing on green, then walking on along the sidewalk."""
    rng = book.rng
    for _ in range(int(rng.integers(*cfg.crossers, endpoint=True))):
        side = rng.choice([-1.0, 1.0])
        along = si - 11.0 + rng.uniform(-1.8, 1.8)
        bx, by, bh = centre.pose(along)
        b_pt, tt = np.array([bx, by]), np.array([np.cos(bh), np.sin(bh)])
        nn = np.array([-np.sin(bh), np.cos(bh)])
        start = b_pt + side * nn * rng.uniform(9.6, 11.0)
        end = b_pt - side * nn * 10.6
        direction = tt if rng.random() < 0.5 else -tt
        turn = bezier(end, -side * nn, end + direction * 3.0 - side * nn * 0.6, direction, 1.2)
        tail = (
            end
            + direction * 3.0
            - side * nn * 0.6
            + np.linspace(0.5, 160, 200)[:, None] * direction
        )
        pts = np.concatenate([np.linspace(start, end, 20), turn[1:], tail])
        path = Polyline(pts)
        path.stops = [(0.6, PedLight(light))]
        book.add("Pedestrian", path, rng.uniform(0.0, 0.5), 0.0, rng.uniform(1.0, 1.6), "crosser")


def _parked_vehicles(
    book: PlanBook, centre: Polyline, side: float, span, is_free, cfg: WorldSettings
) -> None:
    """Parked vehicles along the kerb of ``side`` (-1 right, +1 left) over base arc lengths
    ``span`` (m), away from intersections; a fifth of them face the other way. Spaced
    (``cfg.parking``) or in rows (bumper gaps 0.4-2.5 m, a driveway or empty stretch of
    6-30 m after one car in seven, and 0-20 cm of slack to the kerb)."""
    rng = book.rng
    rows = cfg.parking == "rows"
    s = span[0]
    while s < span[1]:
        if rows:
            s += rng.uniform(0.4, 2.5) if rng.random() < 6 / 7 else rng.uniform(6.0, 30.0)
            if not is_free(s, 4.0):
                continue
        else:
            s += rng.uniform(5.0, 9.0) if rng.random() < 0.7 else rng.uniform(12.0, 40.0)
            if not is_free(s, 4.0) or rng.random() > cfg.parked_per_100m / 3.0:
                continue
        cls = book.vehicle_cls()
        size = sample_size(cls, rng)
        s += size[1] / 2 if rows else 0.0  # rows: s is the rear bumper, move to the centre
        x, y, h = centre.pose(s)
        kerb_slack = float(rng.uniform(0.0, 0.2)) if rows else 0.0
        off = side * (ROAD_HALF + 0.25 + kerb_slack + size[0] / 2)
        px, py = x - np.sin(h) * off, y + np.cos(h) * off
        yaw = h + (0.0 if rng.random() < 0.8 else np.pi) + rng.normal(0, 0.03)
        box = np.array([px, py, 0.0, *size, yaw])
        book.plans.append(
            Plan(cls, size, None, 0.0, 0.0, 0.0, agent_style(cls, rng), box, True, "parked")
        )
        s += size[1] / 2 if rows else size[1]


def _walkers(
    book: PlanBook,
    centre: Polyline,
    side: float,
    span,
    is_free,
    duration: float,
    cfg: WorldSettings,
) -> None:
    """Sidewalk walkers on ``side`` (both directions) over ``span`` (m), a few standing still
    and some stopping for a while."""
    rng = book.rng
    n_walk = int(rng.poisson(cfg.walkers_per_100m * (span[1] - span[0]) / 100.0))
    for _ in range(n_walk):
        forward = rng.random() < 0.5
        # walkers keep to their half of the sidewalk by direction (no head-on overlaps)
        off = side * (rng.uniform(10.2, 10.8) if forward == (side < 0) else rng.uniform(11.8, 12.4))
        walk = centre.offset(off)
        if not forward:
            walk = walk.reversed()
        base = rng.uniform(*span)
        if not is_free(base, 2.0):
            continue
        s0 = walk.s_of_base(base)
        v = rng.uniform(0.9, 1.6) if rng.random() < 0.85 else 0.0
        stops = [(rng.uniform(0, duration), rng.uniform(2, 10))] if rng.random() < 0.3 else []
        book.add("Pedestrian", walk, s0, 0.0, v, "walker", stops=stops)
