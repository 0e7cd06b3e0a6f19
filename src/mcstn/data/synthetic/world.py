"""Scene generation and motion: a curved main road with cross roads and traffic lights,
buildings, poles, trees and bushes along it, parked vehicles, lane-following traffic with
car-following, braking at red lights and turns, pedestrians on sidewalks and crosswalks,
cyclists, and a moving ego vehicle carrying the LiDAR.

World frame: x, y on the ground plane (metres), z up (ground height field around z = 0).
Frames are 10 Hz (``DT`` = 0.1 s). A :class:`Scene` gives, per frame, the sensor pose and the
objects' boxes and primitives in the sensor (velodyne) frame.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from mcstn.data.synthetic.sensor import Ground, Primitives
from mcstn.data.synthetic.shapes import (
    CLASSES,
    PartList,
    building,
    bush,
    object_parts,
    place,
    pole,
    sample_size,
    tree,
    wall,
)
from mcstn.data.synthetic.vehicles import vehicle_style
from mcstn.geometry.boxes import bev_corners, normalize_angle, rotation_z

DT = 0.1  # seconds between frames (10 Hz)
LANE = 3.5  # lane width (m)
ROAD_HALF = 7.0  # main road half width: two lanes per direction (m)


# ---------------------------------------------------------------------- paths
class Path:
    """A polyline (N, 2) resampled every ``step`` m with arc length ``s``, unwrapped tangent
    heading and curvature; ``base_s`` maps samples to the arc length of a reference line."""

    def __init__(self, pts: np.ndarray, base_s: np.ndarray | None = None, step: float = 0.5):
        pts = np.asarray(pts, dtype=np.float64)
        seg = np.hypot(*np.diff(pts, axis=0).T)
        keep = np.concatenate([[True], seg > 1e-6])
        pts = pts[keep]
        s_raw = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        n = max(2, int(np.ceil(s_raw[-1] / step)) + 1)
        s = np.linspace(0.0, s_raw[-1], n)
        self.pts = np.stack([np.interp(s, s_raw, pts[:, 0]), np.interp(s, s_raw, pts[:, 1])], 1)
        if base_s is not None:
            self.base_s = np.interp(s, s_raw, np.asarray(base_s, dtype=np.float64)[keep])
        else:
            self.base_s = s.copy()
        self.s = s
        d = np.gradient(self.pts, s, axis=0)
        self.heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        self.kappa = np.gradient(self.heading, s)
        self.stops: list[tuple[float, object]] = []  # (s, light) pairs

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def pose(self, s: float | np.ndarray):
        """(x, y, heading) at arc length ``s`` (clipped to the path)."""
        s = np.clip(s, 0.0, self.length)
        return (
            np.interp(s, self.s, self.pts[:, 0]),
            np.interp(s, self.s, self.pts[:, 1]),
            np.interp(s, self.s, self.heading),
        )

    def offset(self, d: float) -> Path:
        """The line offset ``d`` m to the left (negative: right)."""
        n = np.stack([-np.sin(self.heading), np.cos(self.heading)], 1)
        return Path(self.pts + d * n, self.base_s)

    def reversed(self) -> Path:
        return Path(self.pts[::-1], self.base_s[::-1])

    def s_of_base(self, base: float) -> float:
        """Arc length of this path where the reference arc length equals ``base``."""
        b = self.base_s
        if b[-1] < b[0]:
            return float(np.interp(base, b[::-1], self.s[::-1]))
        return float(np.interp(base, b, self.s))

    def speed_limit(self, v_max: float, a_lat: float = 2.5, decel: float = 2.0) -> np.ndarray:
        """Speed (m/s) per sample so that lateral acceleration stays under ``a_lat`` and the
        agent brakes at ``decel`` before curves."""
        v = np.minimum(v_max, np.sqrt(a_lat / np.maximum(np.abs(self.kappa), 1e-6)))
        ds = np.diff(self.s)
        for i in range(len(v) - 2, -1, -1):
            v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2 * decel * ds[i]))
        return v


def bezier(p0, t0, p1, t1, k: float, n: int = 40) -> np.ndarray:
    """Cubic Bezier from ``p0`` (heading vector ``t0``) to ``p1`` (``t1``), handle length k."""
    u = np.linspace(0.0, 1.0, n)[:, None]
    c0, c1 = p0 + k * t0, p1 - k * t1
    return (1 - u) ** 3 * p0 + 3 * (1 - u) ** 2 * u * c0 + 3 * (1 - u) * u**2 * c1 + u**3 * p1


def road_centreline(rng: np.random.Generator, length: float) -> Path:
    """A smooth road: straights and gentle arcs (radius >= 90 m) with eased curvature."""
    ds = 1.0
    n = int(length / ds) + 1
    kappa = np.zeros(n)
    i = int(rng.uniform(30, 80))
    while i < n:
        seg = int(rng.uniform(60, 220))
        k = 0.0 if rng.random() < 0.4 else rng.choice([-1, 1]) / rng.uniform(90, 400)
        kappa[i : i + seg] = k
        i += seg
    kernel = np.ones(40) / 40
    kappa = np.convolve(kappa, kernel, mode="same")
    heading = np.cumsum(kappa) * ds + rng.uniform(-np.pi, np.pi)
    pts = np.cumsum(np.stack([np.cos(heading), np.sin(heading)], 1) * ds, 0)
    return Path(pts - pts[0], step=1.0)


# ---------------------------------------------------------------------- lights
@dataclass
class Light:
    """A traffic light: red for the main road when ``(t - t0) mod period < red`` (seconds);
    the cross road and its pedestrians get green inside that window, 2 s margins."""

    t0: float
    period: float
    red: float

    def main_red(self, t: float) -> bool:
        return ((t - self.t0) % self.period) < self.red + 1.0

    def cross_green(self, t: float) -> bool:
        return 2.0 < ((t - self.t0) % self.period) < self.red - 2.0


# ---------------------------------------------------------------------- agents
@dataclass
class Agent:
    """One object. ``boxes`` (T, 7) world frame (NaN rows = absent); ``speed`` (T,) m/s;
    ``phase`` (T,) gait/pedal phase (radians); ``style`` colours and shape ratios."""

    cls: str
    size: np.ndarray
    boxes: np.ndarray
    speed: np.ndarray
    phase: np.ndarray
    style: dict = field(default_factory=dict)
    labelled: bool = True
    kind: str = ""

    def active(self, t: int) -> bool:
        return bool(np.isfinite(self.boxes[t, 0]))


@dataclass
class _Plan:
    cls: str
    size: np.ndarray
    path: Path | None
    s0: float
    t_start: float
    v_cruise: float
    style: dict
    static_box: np.ndarray | None = None
    labelled: bool = True
    kind: str = ""
    relative_to_ego: bool = False  # s0 is an offset from the ego's base arc length
    stops: list = field(default_factory=list)  # (t0, duration) seconds of voluntary stops
    accel: float = 2.0
    vlim: np.ndarray | None = None


# ---------------------------------------------------------------------- scene
@dataclass
class Scene:
    """A generated (or replayed, or hand-built) scene. ``ego`` (T, 4) sensor pose in the world
    (x, y, z, yaw); ``static`` primitives in the world frame; ``ground`` world height field."""

    n_frames: int
    ground: Ground | None
    static: Primitives
    agents: list[Agent]
    ego: np.ndarray
    ground_albedo: object = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.static):
            corners = np.abs(np.einsum("mij,mj->mi", np.abs(self.static.rot), self.static.half))
            self._static_r = np.hypot(corners[:, 0], corners[:, 1])
        else:
            self._static_r = np.zeros(0)

    def world_to_sensor(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """(R, c) such that p_sensor = R @ p_world + c."""
        x, y, z, yaw = self.ego[t]
        rot = rotation_z(-float(yaw))
        return rot, -rot @ np.array([x, y, z])

    def boxes_at(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """(agent indices (K,), boxes (K, 7) in the sensor frame) of the agents present."""
        idx = [i for i, a in enumerate(self.agents) if a.active(t)]
        if not idx:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 7))
        world = np.stack([self.agents[i].boxes[t] for i in idx])
        rot, c = self.world_to_sensor(t)
        out = world.copy()
        out[:, :3] = world[:, :3] @ rot.T + c
        out[:, 6] = normalize_angle(world[:, 6] - self.ego[t, 3])
        return np.array(idx, dtype=np.int64), out

    def primitives_at(self, t: int, max_range: float = 120.0) -> Primitives:
        """All primitives (static + objects) within ``max_range`` (+ size) in the sensor frame;
        ``owner`` = agent index for object parts, -1 for static geometry."""
        rot, c = self.world_to_sensor(t)
        items = []
        if len(self.static):
            d = np.hypot(
                self.static.centres[:, 0] - self.ego[t, 0],
                self.static.centres[:, 1] - self.ego[t, 1],
            )
            near = d < max_range + self._static_r
            items.append(self.static.select(near).transformed(rot, c))
        idx, boxes = self.boxes_at(t)
        for i, box in zip(idx, boxes):
            if np.hypot(box[0], box[1]) > max_range + box[4]:
                continue
            a = self.agents[i]
            parts = object_parts(a.cls, a.size, float(a.phase[t]), a.style, float(a.speed[t]))
            items.append(place(parts, box, int(i)))
        return Primitives.concat(items)


def scene_from_boxes(
    objects: list[tuple[str, np.ndarray]],
    ground_z: float = -1.73,
    static: Primitives | None = None,
    seed: int = 0,
) -> Scene:
    """A hand-built scene in the sensor frame of a static ego at the origin: ``objects`` are
    (class, box) pairs with box (7,) for one frame or (T, 7) per frame (sensor frame, m);
    the ground is the plane z = ``ground_z``. ``static`` adds world (= sensor) primitives."""
    rng = np.random.default_rng(seed)
    agents = []
    n_frames = 1
    for _, box in objects:
        n_frames = max(n_frames, len(np.atleast_2d(box)))
    for cls, box in objects:
        box = np.atleast_2d(np.asarray(box, dtype=np.float64))
        if len(box) < n_frames:
            box = np.concatenate([box, np.full((n_frames - len(box), 7), np.nan)])
        agents.append(_replayed_agent(cls, box, _style(cls, rng)))
    ego = np.zeros((n_frames, 4))
    return Scene(n_frames, Ground(z0=ground_z), static or Primitives.empty(), agents, ego)


def _replayed_agent(cls: str, boxes: np.ndarray, style: dict, labelled=True) -> Agent:
    finite = np.isfinite(boxes[:, 0])
    step = np.zeros(len(boxes))
    if finite.sum() > 1:
        centres = np.where(finite[:, None], boxes[:, :2], np.nan)
        d = np.hypot(*np.diff(centres, axis=0).T)
        step[1:] = np.nan_to_num(d, nan=0.0)
    speed = step / DT
    phase = np.cumsum(step) * 2 * np.pi / (1.4 if cls == "Pedestrian" else 2.1)
    size = boxes[finite][0, [3, 4, 5]] if finite.any() else np.array([1.0, 1.0, 1.0])
    return Agent(cls, size, boxes, speed, phase, style, labelled, "replay")


def _style(cls: str, rng: np.random.Generator) -> dict:
    if cls in ("Car", "Van"):
        return vehicle_style(cls, rng)
    return {
        "paint": float(rng.uniform(0.1, 0.5)),
        "trousers": float(rng.uniform(0.08, 0.3)),
        "jacket": float(rng.uniform(0.1, 0.5)),
        "stride": float(rng.uniform(0.35, 0.5)),
    }


# ---------------------------------------------------------------------- generation
@dataclass
class WorldSettings:
    """Knobs of the generator (densities are per 100 m of road and side unless noted)."""

    sensor_height: float = 1.73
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


def generate_scene(
    rng: np.random.Generator,
    n_frames: int,
    classes=CLASSES,
    settings: WorldSettings | None = None,
) -> Scene:
    """Generate one scene of ``n_frames`` 10 Hz frames with objects of ``classes``."""
    cfg = settings or WorldSettings()
    classes = tuple(classes)
    duration = n_frames * DT
    s_ego0 = 200.0
    length = s_ego0 + 14.0 * duration + 300.0
    centre = road_centreline(rng, length)
    fwd_in, fwd_out = centre.offset(-LANE / 2), centre.offset(-1.5 * LANE)
    bwd_in, bwd_out = centre.offset(LANE / 2).reversed(), centre.offset(1.5 * LANE).reversed()
    ground = Ground(
        z0=0.0,
        slope=tuple(rng.normal(0, 0.008, 2)),
        waves=np.array(
            [
                [
                    rng.uniform(0.03, 0.2),
                    *(2 * np.pi / rng.uniform(40, 160) * _unit(rng)),
                    rng.uniform(0, 6.3),
                ]
                for _ in range(3)
            ]
        ),
        albedo=float(rng.uniform(0.15, 0.25)),
    )
    v_ego = float(rng.uniform(6.0, 11.0))
    # intersections with lights: the first one is reached early, so the ego waits at a red
    inters = []
    s_int = s_ego0 + max(35.0, v_ego * rng.uniform(2.5, 0.3 * duration + 3.0)) + 14.0
    while s_int < length - 80:
        t_arrive = (s_int - 14 - s_ego0) / v_ego
        period = float(rng.uniform(34, 48))
        red = float(rng.uniform(0.45, 0.55) * period)
        t0 = t_arrive - rng.uniform(0.0, 4.0) if not inters else rng.uniform(0, period)
        inters.append((s_int, Light(t0, period, red)))
        s_int += rng.uniform(180, 320)
    # lanes stop at the lights
    for path in (fwd_in, fwd_out):
        path.stops = [(path.s_of_base(si - 14.0), lt) for si, lt in inters]
    for path in (bwd_in, bwd_out):
        path.stops = [(path.s_of_base(si + 14.0), lt) for si, lt in inters]
    plans: list[_Plan] = []
    vehicle_classes = [c for c in ("Car", "Van") if c in classes]

    def vehicle_cls() -> str | None:
        if not vehicle_classes:
            return None
        if len(vehicle_classes) == 2:
            return "Van" if rng.random() < cfg.van_fraction else "Car"
        return vehicle_classes[0]

    def add(cls, path, s0, t_start, v, kind, relative=False, static_box=None, stops=None):
        size = sample_size(cls, rng)
        plans.append(
            _Plan(
                cls,
                size,
                path,
                float(s0),
                float(t_start),
                float(v),
                _style(cls, rng),
                static_box,
                True,
                kind,
                relative,
                stops or [],
                accel={"Pedestrian": 1.0, "Cyclist": 1.0}.get(cls, float(rng.uniform(1.5, 2.5))),
            )
        )

    # the ego (never rendered or labelled)
    ego_stops = []
    if rng.random() < 0.3:
        ego_stops.append((rng.uniform(0.2, 0.8) * duration, rng.uniform(3.0, 8.0)))
    plans.append(
        _Plan(
            "Car",
            np.array([1.8, 4.5, 1.6]),
            fwd_in,
            fwd_in.s_of_base(s_ego0),
            0.0,
            v_ego,
            {},
            None,
            False,
            "ego",
            stops=ego_stops,
            accel=2.0,
        )
    )
    # vehicles near the ego, same direction (they stay close for many frames)
    cls_list = []
    if vehicle_classes:
        cls_list += [
            vehicle_cls() for _ in range(int(rng.integers(*cfg.vehicles_near, endpoint=True)))
        ]
        if "Van" in vehicle_classes and "Van" not in cls_list:
            cls_list[int(rng.integers(len(cls_list)))] = "Van"
    used: list[tuple[Path, float]] = [(fwd_in, s_ego0)]
    for cls in cls_list:
        for _ in range(20):
            path = fwd_in if rng.random() < 0.5 else fwd_out
            base = s_ego0 + rng.uniform(-30, 70)
            if all(abs(base - s) > 11 or p is not path for p, s in used):
                used.append((path, base))
                turn = (
                    _turn_path(path is fwd_in, centre, inters, base)
                    if rng.random() < 0.25
                    else None
                )
                lane = turn or path
                add(cls, lane, lane.s_of_base(base), 0.0, v_ego * rng.uniform(0.8, 1.25), "near")
                break
    # cyclists near the ego on the right edge, same direction; some on the far side
    if "Cyclist" in classes:
        edge = centre.offset(-ROAD_HALF + 0.7)
        edge.stops = [(edge.s_of_base(si - 13.0), lt) for si, lt in inters]
        edge_b = centre.offset(ROAD_HALF - 0.7).reversed()
        edge_b.stops = [(edge_b.s_of_base(si + 13.0), lt) for si, lt in inters]
        for _ in range(int(rng.integers(*cfg.cyclists_near, endpoint=True))):
            base = s_ego0 + rng.uniform(10, 60)
            add("Cyclist", edge, edge.s_of_base(base), 0.0, rng.uniform(4.0, 7.0), "near")
        for t in _poisson(rng, 0.03, duration):
            add("Cyclist", edge_b, 110.0, t, rng.uniform(3.5, 6.5), "oncoming", relative=True)
    # oncoming and following traffic, entering from beyond the range
    for t in _poisson(rng, cfg.oncoming_per_s, duration, start=-8.0):
        cls = vehicle_cls()
        if cls:
            path = bwd_in if rng.random() < 0.6 else bwd_out
            add(
                cls,
                path,
                125.0 + min(t, 0.0) * 10.0,
                max(t, 0.0),
                rng.uniform(8, 14),
                "oncoming",
                True,
            )
    for t in _poisson(rng, cfg.behind_per_s, duration):
        cls = vehicle_cls()
        if cls:
            add(cls, fwd_out, -90.0, t, v_ego * rng.uniform(1.2, 1.5), "behind", True)
    # cross traffic at every intersection
    for si, light in inters:
        cx, cy, ch = centre.pose(si)
        c_pt = np.array([cx, cy])
        n_dir = np.array([-np.sin(ch), np.cos(ch)])
        for sign in (1.0, -1.0):
            u = sign * n_dir
            left = np.array([-u[1], u[0]])
            a = np.linspace(-150, 150, 301)[:, None]
            path = Path(c_pt + a * u - (LANE / 2) * left)
            path.stops = [(150.0 - ROAD_HALF - 6.0, _CrossLight(light))]
            for t in _poisson(rng, cfg.cross_per_s / 2, duration, start=-5.0):
                cls = vehicle_cls()
                if cls:
                    add(cls, path, max(0.0, -t) * 10.0, max(t, 0.0), rng.uniform(7, 12), "cross")
        # pedestrians waiting at the crosswalk, crossing on green, then walking on
        if "Pedestrian" in classes:
            for _ in range(int(rng.integers(*cfg.crossers, endpoint=True))):
                side = rng.choice([-1.0, 1.0])
                along = si - 11.0 + rng.uniform(-1.8, 1.8)
                bx, by, bh = centre.pose(along)
                b_pt, tt = np.array([bx, by]), np.array([np.cos(bh), np.sin(bh)])
                nn = np.array([-np.sin(bh), np.cos(bh)])
                start = b_pt + side * nn * rng.uniform(9.6, 11.0)
                end = b_pt - side * nn * 10.6
                direction = tt if rng.random() < 0.5 else -tt
                turn = bezier(
                    end, -side * nn, end + direction * 3.0 - side * nn * 0.6, direction, 1.2
                )
                tail = (
                    end
                    + direction * 3.0
                    - side * nn * 0.6
                    + np.linspace(0.5, 160, 200)[:, None] * direction
                )
                pts = np.concatenate([np.linspace(start, end, 20), turn[1:], tail])
                path = Path(pts)
                path.stops = [(0.6, _PedLight(light))]
                add(
                    "Pedestrian", path, rng.uniform(0.0, 0.5), 0.0, rng.uniform(1.0, 1.6), "crosser"
                )
    # parked vehicles along both kerbs, and static scenery
    span = (s_ego0 - 150.0, min(length - 10.0, s_ego0 + 11.0 * duration + 150.0))
    static = PartList()
    free = [(si - 26.0, si + 20.0) for si, _ in inters]

    def is_free(s: float, margin: float = 0.0) -> bool:
        return all(not (lo - margin < s < hi + margin) for lo, hi in free)

    for side in (-1.0, 1.0):
        if vehicle_classes:
            s = span[0]
            while s < span[1]:
                s += rng.uniform(5.0, 9.0) if rng.random() < 0.7 else rng.uniform(12.0, 40.0)
                if not is_free(s, 4.0) or rng.random() > cfg.parked_per_100m / 3.0:
                    continue
                cls = vehicle_cls()
                size = sample_size(cls, rng)
                x, y, h = centre.pose(s)
                off = side * (ROAD_HALF + 0.25 + size[0] / 2)
                px, py = x - np.sin(h) * off, y + np.cos(h) * off
                yaw = h + (0.0 if rng.random() < 0.8 else np.pi) + rng.normal(0, 0.03)
                box = np.array([px, py, 0.0, *size, yaw])
                plans.append(
                    _Plan(cls, size, None, 0.0, 0.0, 0.0, _style(cls, rng), box, True, "parked")
                )
                s += size[1]
        # sidewalk walkers (both directions), a few standing still
        if "Pedestrian" in classes:
            n_walk = int(rng.poisson(cfg.walkers_per_100m * (span[1] - span[0]) / 100.0))
            for _ in range(n_walk):
                forward = rng.random() < 0.5
                # walkers keep to their half of the sidewalk by direction (no head-on overlaps)
                off = side * (
                    rng.uniform(10.2, 10.8) if forward == (side < 0) else rng.uniform(11.8, 12.4)
                )
                walk = centre.offset(off)
                if not forward:
                    walk = walk.reversed()
                base = rng.uniform(*span)
                if not is_free(base, 2.0):
                    continue
                s0 = walk.s_of_base(base)
                v = rng.uniform(0.9, 1.6) if rng.random() < 0.85 else 0.0
                stops = (
                    [(rng.uniform(0, duration), rng.uniform(2, 10))] if rng.random() < 0.3 else []
                )
                add("Pedestrian", walk, s0, 0.0, v, "walker", stops=stops)
        _scenery(static, centre, side, span, is_free, ground, rng, cfg)
    for si, _ in inters:
        _cross_scenery(static, centre, si, ground, rng)
    agents = _simulate(plans, n_frames, ground, rng)
    agents = _remove_overlaps(agents)
    ego_agent = agents.pop(0)
    ego = np.zeros((n_frames, 4))
    ego[:, 0], ego[:, 1], ego[:, 3] = (
        ego_agent.boxes[:, 0],
        ego_agent.boxes[:, 1],
        ego_agent.boxes[:, 6],
    )
    ego[:, 2] = ground.height(ego[:, 0], ego[:, 1]) + cfg.sensor_height
    waves = np.array(
        [
            [0.04, *(2 * np.pi / rng.uniform(8, 30) * _unit(rng)), rng.uniform(0, 6)]
            for _ in range(2)
        ]
    )
    albedo = _GroundAlbedo(ground.albedo, waves)
    return Scene(
        n_frames,
        _below_labels(ground, rng),
        static.build(-1),
        agents,
        ego,
        albedo,
        {"intersections": len(inters)},
    )


def _below_labels(ground: Ground, rng: np.random.Generator) -> Ground:
    """The rendered ground, 2-10 cm below the label boxes' bottoms: like real labels, whose
    boxes start above the road surface, the boxes then hold almost no ground points (the
    objects float by as much, which no ray can see)."""
    return dataclasses.replace(ground, z0=ground.z0 - float(rng.uniform(0.02, 0.1)))


class _GroundAlbedo:
    def __init__(self, base: float, waves: np.ndarray) -> None:
        self.base, self.waves = base, waves

    def __call__(self, x, y):
        out = np.full(np.shape(x), self.base)
        for a, kx, ky, phi in self.waves:
            out = out + a * np.sin(kx * x + ky * y + phi)
        return np.clip(out, 0.02, 0.9)


class _CrossLight:
    def __init__(self, light: Light) -> None:
        self.light = light

    def main_red(self, t: float) -> bool:  # "red" for the cross road
        return not self.light.cross_green(t)


class _PedLight(_CrossLight):
    def main_red(self, t: float) -> bool:
        return (
            not self.light.cross_green(t)
            or ((t - self.light.t0) % self.light.period) > self.light.red - 7.0
        )


def _unit(rng: np.random.Generator) -> np.ndarray:
    a = rng.uniform(0, 2 * np.pi)
    return np.array([np.cos(a), np.sin(a)])


def _poisson(rng, rate: float, duration: float, start: float = 0.0) -> list[float]:
    out, t = [], start
    if rate <= 0:
        return out
    while True:
        t += rng.exponential(1.0 / rate)
        if t >= duration:
            return out
        out.append(t)


def _turn_path(inner: bool, centre: Path, inters, s0: float) -> Path | None:
    """A lane that turns at the next intersection ahead of base arc length ``s0`` (left
    from the inner lane, right from the outer lane)."""
    ahead = [si for si, _ in inters if si - 25.0 > s0]
    if not ahead:
        return None
    si = ahead[0]
    cx, cy, ch = centre.pose(si)
    c = np.array([cx, cy])
    t_dir, n_dir = np.array([np.cos(ch), np.sin(ch)]), np.array([-np.sin(ch), np.cos(ch)])
    lane_off = -LANE / 2 if inner else -1.5 * LANE
    s_a = si - 9.0
    base = np.arange(0.0, s_a, 1.0)
    x, y, h = centre.pose(base)
    lane_pts = np.stack([x - np.sin(h) * lane_off, y + np.cos(h) * lane_off], 1)
    a_pt, a_dir = lane_pts[-1], np.array([np.cos(h[-1]), np.sin(h[-1])])
    if inner:  # left turn onto the cross lane heading +n
        u = n_dir
        b_pt = c + 9.0 * u + (LANE / 2) * t_dir
    else:  # right turn onto the cross lane heading -n
        u = -n_dir
        b_pt = c + 9.0 * u - (LANE / 2) * t_dir
    k = 0.55 * np.linalg.norm(b_pt - a_pt) / np.sqrt(2)
    arc = bezier(a_pt, a_dir, b_pt, u, k)
    tail = b_pt + np.linspace(1.0, 140.0, 140)[:, None] * u
    pts = np.concatenate([lane_pts, arc[1:], tail])
    base_s = np.concatenate([base, np.full(len(arc) - 1 + len(tail), s_a)])
    path = Path(pts, base_s)
    stop_s = path.s_of_base(si - 14.0 - 1e-6) if si - 14.0 < s_a else None
    light = dict(inters)[si]
    path.stops = [(stop_s, light)] if stop_s is not None else []
    return path


def _scenery(parts: PartList, centre: Path, side: float, span, is_free, ground, rng, cfg) -> None:
    """Buildings / walls, lamp posts, trees and bushes along one side of the main road."""

    def at(s, off):
        x, y, h = centre.pose(s)
        return x - np.sin(h) * off, y + np.cos(h) * off, h

    s = span[0] - 40.0
    while s < span[1] + 40.0:
        gap = rng.uniform(1.0, 14.0)
        blen = rng.uniform(8.0, 32.0)
        s_mid = s + gap + blen / 2
        s += gap + blen
        if not is_free(s_mid, blen / 2 + 2.0):
            continue
        if rng.random() < 0.2:
            off = side * (13.6 + rng.uniform(0.0, 1.0))
            x, y, h = at(s_mid, off)
            wall(
                parts,
                x,
                y,
                h,
                blen,
                0.3,
                rng.uniform(1.0, 2.6),
                ground.height(x, y),
                rng.uniform(0.2, 0.5),
            )
        elif rng.random() < 0.9:
            depth = rng.uniform(8.0, 20.0)
            off = side * (13.6 + rng.uniform(0.0, 4.0) + depth / 2)
            x, y, h = at(s_mid, off)
            building(
                parts,
                x,
                y,
                h,
                blen,
                depth,
                rng.uniform(4.0, 20.0),
                ground.height(x, y),
                rng.uniform(0.15, 0.55),
            )
        if rng.random() < 0.4 and gap > 3.0:
            x, y, h = at(s - blen - gap / 2, side * 13.7)
            bush(parts, x, y, ground.height(x, y), rng, h)
    s = span[0] - 40.0 + rng.uniform(0, 30)
    while s < span[1] + 40.0:
        if is_free(s, 1.0):
            x, y, h = at(s, side * 9.3)
            pole(
                parts,
                x,
                y,
                ground.height(x, y),
                rng.uniform(6.0, 9.0),
                0.12,
                0.35,
                lamp=1.8,
                yaw=h - side * np.pi / 2,
            )
        s += rng.uniform(28.0, 40.0)
    s = span[0] - 40.0
    while s < span[1] + 40.0:
        s += rng.uniform(6.0, 18.0) * 5.0 / max(cfg.trees_per_100m, 0.1)
        if is_free(s, 2.0) and rng.random() < 0.7:
            x, y, _ = at(s, side * rng.uniform(9.2, 9.5))
            tree(parts, x, y, ground.height(x, y), rng)


def _cross_scenery(parts: PartList, centre: Path, si: float, ground, rng) -> None:
    """Trees, poles and a few buildings along a cross road."""
    cx, cy, ch = centre.pose(si)
    t_dir, n_dir = np.array([np.cos(ch), np.sin(ch)]), np.array([-np.sin(ch), np.cos(ch)])
    c = np.array([cx, cy])
    for sign in (-1.0, 1.0):
        for side in (-1.0, 1.0):
            a = 16.0 + rng.uniform(0, 6)
            while a < 110.0:
                p = c + sign * a * n_dir + side * rng.uniform(7.0, 8.5) * t_dir
                if rng.random() < 0.6:
                    tree(parts, p[0], p[1], ground.height(p[0], p[1]), rng)
                else:
                    pole(
                        parts, p[0], p[1], ground.height(p[0], p[1]), rng.uniform(6, 9), 0.12, 0.35
                    )
                a += rng.uniform(8.0, 20.0)
            a = 24.0
            while a < 110.0:
                blen = rng.uniform(10.0, 25.0)
                depth = rng.uniform(8.0, 16.0)
                p = (
                    c
                    + sign * (a + blen / 2) * n_dir
                    + side * (12.0 + depth / 2 + rng.uniform(0, 5)) * t_dir
                )
                if rng.random() < 0.7:
                    building(
                        parts,
                        p[0],
                        p[1],
                        ch + np.pi / 2,
                        blen,
                        depth,
                        rng.uniform(4, 15),
                        ground.height(p[0], p[1]),
                        rng.uniform(0.15, 0.5),
                    )
                a += blen + rng.uniform(2.0, 15.0)


# ---------------------------------------------------------------------- motion
def _simulate(plans: list[_Plan], n_frames: int, ground: Ground, rng) -> list[Agent]:
    """Integrate every plan at 10 Hz: cruise speed with random changes, voluntary stops, curve
    speed limits, red lights (stop if comfortable), and car-following on anything ahead."""
    n = len(plans)
    boxes = np.full((n, n_frames, 7), np.nan)
    speed = np.zeros((n, n_frames))
    s = np.array([p.s0 for p in plans], dtype=np.float64)
    v = np.array([p.v_cruise for p in plans], dtype=np.float64)
    state = np.zeros(n, dtype=np.int8)  # 0 pending, 1 active, 2 done
    cruise = v.copy()
    next_change = rng.uniform(4.0, 15.0, n)
    size = np.stack([p.size for p in plans])
    is_ped = np.array([p.cls == "Pedestrian" for p in plans])
    for i, p in enumerate(plans):
        if p.path is not None:
            p.vlim = p.path.speed_limit(
                max(p.v_cruise * 1.3, 0.1), a_lat=2.5 if not is_ped[i] else 5.0
            )
        if p.static_box is not None:
            box = p.static_box.copy()
            box[2] = ground.height(box[0], box[1]) + box[5] / 2
            boxes[i, :] = box
            state[i] = 3  # static
    pos = np.zeros((n, 3))  # x, y, heading
    ego_path = plans[0].path
    for f in range(n_frames):
        t = f * DT
        # activate pending plans
        for i in np.flatnonzero(state == 0):
            p = plans[i]
            if t + 1e-9 < p.t_start:
                continue
            s0 = p.s0
            if p.relative_to_ego:
                target = np.interp(s[0], ego_path.s, ego_path.base_s) + p.s0
                lo, hi = np.min(p.path.base_s), np.max(p.path.base_s)
                if not lo + 1.0 < target < hi - 1.0:
                    state[i] = 2
                    continue
                s0 = p.path.s_of_base(target)
            x, y, h = p.path.pose(s0)
            active = np.flatnonzero(state == 1)
            if len(active) and np.min(np.hypot(pos[active, 0] - x, pos[active, 1] - y)) < 10.0:
                continue  # the spawn point is busy: try again next frame
            s[i], state[i], pos[i] = s0, 1, (x, y, h)
        act = np.flatnonzero(state == 1)
        if not len(act):
            continue
        for i in act:
            pos[i] = plans[i].path.pose(s[i])
        # leaders: anything (moving or static) ahead in a corridor, similar heading
        others = np.flatnonzero((state == 1) | (state == 3))
        ox = np.where(state[others, None] == 3, boxes[others, f][:, [0, 1, 6]], pos[others])
        for i in act:
            p = plans[i]
            if p.v_cruise <= 0 and not p.stops:
                speed[i, f] = 0.0
                v[i] = 0.0
            else:
                if t >= next_change[i]:
                    cruise[i] = p.v_cruise * rng.uniform(0.75, 1.15)
                    next_change[i] = t + rng.uniform(4.0, 15.0)
                target = cruise[i]
                for t0, dur in p.stops:
                    if t0 <= t < t0 + dur:
                        target = 0.0
                k = min(int(s[i] / 0.5), len(p.vlim) - 1)
                target = min(target, p.vlim[k])
                for s_stop, light in p.path.stops:
                    if s_stop is None:
                        continue
                    gap = s_stop - s[i] - size[i, 1] / 2
                    if gap > -0.5 and gap < 60.0 and light.main_red(t):
                        need = v[i] ** 2 / (2 * max(gap, 0.05))
                        if need < 4.5 or v[i] < 0.5:
                            target = min(target, np.sqrt(2 * 2.5 * max(gap - 0.3, 0.0)))
                # car following
                dx = ox[:, 0] - pos[i, 0]
                dy = ox[:, 1] - pos[i, 1]
                c, sn = np.cos(pos[i, 2]), np.sin(pos[i, 2])
                fx = c * dx + sn * dy
                fy = -sn * dx + c * dy
                dh = np.abs(normalize_angle(ox[:, 2] - pos[i, 2]))
                same = (dh < 0.8) | (is_ped[others] & ~is_ped[i]) | (state[others] == 3)
                corridor = np.abs(fy) < (size[others, 0] + size[i, 0]) / 2 + 0.25
                ahead = (fx > 0.1) & corridor & same & (others != i)
                if ahead.any():
                    j = np.argmin(np.where(ahead, fx, np.inf))
                    oj = others[j]
                    gap = fx[j] - (size[i, 1] + size[oj, 1]) / 2
                    gmin = 0.6 if is_ped[i] else 2.0
                    v_l = v[oj] if state[oj] == 1 and dh[j] < 0.8 else 0.0
                    safe = min(
                        np.sqrt(v_l**2 + 2 * 3.0 * max(gap - gmin, 0.0)),
                        max(gap - gmin, 0.0) / 1.2 + v_l,
                    )
                    target = min(target, safe)
                acc = p.accel
                v[i] = float(np.clip(target, max(v[i] - 6.0 * DT, 0.0), v[i] + acc * DT))
            s_next = s[i] + v[i] * DT
            if s_next >= plans[i].path.length - 0.01:
                state[i] = 2
                continue
            x, y, h = pos[i]
            z = ground.height(x, y) + size[i, 2] / 2
            boxes[i, f] = (x, y, z, size[i, 0], size[i, 1], size[i, 2], normalize_angle(h))
            speed[i, f] = v[i]
            s[i] = s_next
    agents = []
    for i, p in enumerate(plans):
        step = speed[i] * DT
        stride = 1.4 if p.cls == "Pedestrian" else 2.2
        phase = np.cumsum(step) * 2 * np.pi / stride + rng.uniform(0, 2 * np.pi)
        agents.append(Agent(p.cls, p.size, boxes[i], speed[i], phase, p.style, p.labelled, p.kind))
    return agents


def _remove_overlaps(agents: list[Agent]) -> list[Agent]:
    """Drop agents whose footprint ever overlaps an earlier agent's (the ego is first)."""
    keep: list[int] = []
    for j, a in enumerate(agents):
        ok = True
        for i in keep:
            b = agents[i]
            both = np.isfinite(a.boxes[:, 0]) & np.isfinite(b.boxes[:, 0])
            if not both.any():
                continue
            ra = np.hypot(a.size[0], a.size[1]) / 2
            rb = np.hypot(b.size[0], b.size[1]) / 2
            d = np.hypot(a.boxes[both, 0] - b.boxes[both, 0], a.boxes[both, 1] - b.boxes[both, 1])
            close = d < ra + rb + 0.1
            if close.any() and _any_overlap(a.boxes[both][close], b.boxes[both][close]):
                ok = False
                break
        if ok:
            keep.append(j)
    return [agents[i] for i in keep]


def _any_overlap(a: np.ndarray, b: np.ndarray, margin: float = 0.1) -> bool:
    """Separating-axis test of BEV rectangles (K, 7) vs (K, 7) grown by ``margin`` m."""
    a = a.copy()
    b = b.copy()
    a[:, 3:5] += margin
    b[:, 3:5] += margin
    ca, cb = bev_corners(a), bev_corners(b)  # (K, 4, 2)
    sep = np.zeros(len(a), dtype=bool)
    for boxes in (a, b):
        for ang in (boxes[:, 6], boxes[:, 6] + np.pi / 2):
            ax = np.stack([np.cos(ang), np.sin(ang)], -1)[:, None]  # (K, 1, 2)
            pa = np.sum(ca * ax, -1)
            pb = np.sum(cb * ax, -1)
            sep |= (pa.max(1) < pb.min(1)) | (pb.max(1) < pa.min(1))
    return bool((~sep).any())


__all__ = [
    "DT",
    "Agent",
    "Path",
    "Scene",
    "WorldSettings",
    "generate_scene",
    "scene_from_boxes",
    "scene_from_labels",
]


# ---------------------------------------------------------------------- replay
def scene_from_labels(
    labels: list,
    calib,
    n_frames: int | None = None,
    classes=CLASSES,
    rng: np.random.Generator | None = None,
    sensor_height: float = 1.73,
    background: bool = True,
) -> tuple[Scene, list]:
    """A scene replaying real KITTI labels (``KittiLabel`` list of one sequence, its
    ``KittiCalibration``): every tracked object of ``classes`` becomes a simulated shape at
    its real box (velodyne frame), the ego is static (world = velodyne frame). The ground is
    the plane fitted to the boxes' bottoms; background scenery avoids every trajectory.
    Returns (scene, the labels kept)."""
    from mcstn.data.labels import labels_to_boxes

    rng = rng or np.random.default_rng(0)
    kept = [lb for lb in labels if lb.type in classes and lb.type != "DontCare"]
    last = max((lb.frame for lb in labels), default=0) + 1
    n_frames = last if n_frames is None else int(n_frames)
    kept = [lb for lb in kept if lb.frame < n_frames]
    boxes_all = labels_to_boxes(kept, calib) if kept else np.zeros((0, 7))
    tracks: dict[tuple[int, str], np.ndarray] = {}
    for lb, box in zip(kept, boxes_all):
        arr = tracks.setdefault((lb.track_id, lb.type), np.full((n_frames, 7), np.nan))
        arr[lb.frame] = box
    agents = [
        _replayed_agent(cls, arr, _style(cls, rng)) for (_, cls), arr in sorted(tracks.items())
    ]
    # ground plane z = a + b x + c y through the box bottoms (least squares)
    if len(boxes_all) >= 3:
        bottoms = boxes_all[:, 2] - boxes_all[:, 5] / 2
        design = np.stack([np.ones(len(boxes_all)), boxes_all[:, 0], boxes_all[:, 1]], 1)
        coef, *_ = np.linalg.lstsq(design, bottoms, rcond=None)
        if not np.all(np.isfinite(coef)) or np.any(np.abs(coef[1:]) > 0.1):
            coef = np.array([float(np.median(bottoms)), 0.0, 0.0])
    else:
        coef = np.array([-sensor_height, 0.0, 0.0])
    ground = Ground(z0=float(coef[0]), slope=(float(coef[1]), float(coef[2])))
    parts = PartList()
    if background:
        _replay_scenery(parts, boxes_all, ground, rng)
    ego = np.zeros((n_frames, 4))
    albedo = _GroundAlbedo(0.2, np.array([[0.04, 0.4, 0.1, 0.0], [0.03, -0.1, 0.3, 1.0]]))
    ground = _below_labels(ground, rng)
    scene = Scene(n_frames, ground, parts.build(-1), agents, ego, albedo, {"replay": True})
    return scene, kept


def _replay_scenery(parts: PartList, boxes: np.ndarray, ground: Ground, rng) -> None:
    """Buildings, trees and poles at random places at least 3 m away from every real box."""
    xy = boxes[:, :2] if len(boxes) else np.zeros((0, 2))
    radius = np.hypot(boxes[:, 3], boxes[:, 4]) / 2 if len(boxes) else np.zeros(0)

    def clear(p, r):
        if np.hypot(*p) < r + 4.0:
            return False
        return not len(xy) or bool(np.all(np.hypot(*(xy - p).T) > r + radius + 3.0))

    for _ in range(60):
        d, a = rng.uniform(15, 90), rng.uniform(-np.pi, np.pi)
        p = np.array([d * np.cos(a), d * np.sin(a)])
        blen, depth = rng.uniform(8, 25), rng.uniform(6, 15)
        if clear(p, np.hypot(blen, depth) / 2):
            building(
                parts,
                p[0],
                p[1],
                a + np.pi / 2 + rng.normal(0, 0.2),
                blen,
                depth,
                rng.uniform(4, 15),
                ground.height(p[0], p[1]),
                rng.uniform(0.15, 0.5),
            )
    for _ in range(80):
        d, a = rng.uniform(6, 60), rng.uniform(-np.pi, np.pi)
        p = np.array([d * np.cos(a), d * np.sin(a)])
        if clear(p, 2.5):
            if rng.random() < 0.6:
                tree(parts, p[0], p[1], ground.height(p[0], p[1]), rng)
            else:
                pole(parts, p[0], p[1], ground.height(p[0], p[1]), rng.uniform(5, 9), 0.12, 0.35)
