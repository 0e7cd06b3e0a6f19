"""Scenes: the objects (:class:`Agent`) and what a frame shows (:class:`Scene`), hand-built
scenes from boxes, agents that replay given boxes, object styles, and the rendered ground
just below the label boxes.

World frame: x, y on the ground plane (metres), z up (ground height field around z = 0).
Frames are 10 Hz (``DT`` = 0.1 s). A :class:`Scene` gives, per frame, the sensor pose and the
objects' boxes and primitives in the sensor (velodyne) frame.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from mcstn.geometry.boxes import normalize_angle, rotation_z
from mcstn.simulator.primitives import Ground, Primitives
from mcstn.simulator.shapes import object_parts, place
from mcstn.simulator.vehicles import vehicle_style

DT = 0.1  # seconds between frames (10 Hz)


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
        agents.append(replayed_agent(cls, box, agent_style(cls, rng)))
    ego = np.zeros((n_frames, 4))
    return Scene(n_frames, Ground(z0=ground_z), static or Primitives.empty(), agents, ego)


def replayed_agent(cls: str, boxes: np.ndarray, style: dict, labelled=True) -> Agent:
    """An agent at given ``boxes`` (T, 7) world frame (NaN rows = absent): size from its first
    box, speed (m/s) and gait phase from the distance its centre moves per frame."""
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


def agent_style(cls: str, rng: np.random.Generator) -> dict:
    """Random colours and shape ratios of an object of class ``cls``."""
    if cls in ("Car", "Van"):
        return vehicle_style(cls, rng)
    return {
        "paint": float(rng.uniform(0.1, 0.5)),
        "trousers": float(rng.uniform(0.08, 0.3)),
        "jacket": float(rng.uniform(0.1, 0.5)),
        "stride": float(rng.uniform(0.35, 0.5)),
    }


ROAD_BELOW = (0.0, 0.04)  # m, default range of the road's depth below the label boxes (§4.11)


def below_labels(
    ground: Ground, rng: np.random.Generator, road_below: tuple[float, float] = ROAD_BELOW
) -> Ground:
    """The rendered ground, U(``road_below``) metres below the label boxes' bottoms (default
    0-4 cm: KITTI's own labels start at the road, design §4.11; the objects float by as much,
    which no ray can see). A negative lower bound lets the road rise above a box's bottom
    (labels drawn into the road), as annotation conventions differ between datasets."""
    lo, hi = float(road_below[0]), float(road_below[1])
    return dataclasses.replace(ground, z0=ground.z0 - float(rng.uniform(lo, hi)))
