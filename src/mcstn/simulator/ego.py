"""The ego vehicle carrying the LiDAR: its plan (never rendered or labelled) and the sensor
poses it gives, world frame (x, y, z m, yaw rad)."""

from __future__ import annotations

import numpy as np

from mcstn.simulator.primitives import Ground
from mcstn.simulator.roads import Polyline
from mcstn.simulator.scene import Agent
from mcstn.simulator.traffic import Plan


def ego_plan(
    rng: np.random.Generator, lane: Polyline, s_base: float, v_ego: float, duration: float
) -> Plan:
    """The ego: a car on ``lane`` from base arc length ``s_base`` (m) at ``v_ego`` m/s; in 3
    of 10 scenes of ``duration`` s it also stops once for 3-8 s."""
    ego_stops = []
    if rng.random() < 0.3:
        ego_stops.append((rng.uniform(0.2, 0.8) * duration, rng.uniform(3.0, 8.0)))
    return Plan(
        "Car",
        np.array([1.8, 4.5, 1.6]),
        lane,
        lane.s_of_base(s_base),
        0.0,
        v_ego,
        {},
        None,
        False,
        "ego",
        stops=ego_stops,
        accel=2.0,
    )


def ego_poses(ego: Agent, ground: Ground, sensor_height: float) -> np.ndarray:
    """(T, 4) sensor poses (x, y, z, yaw) of the simulated ego: its box centre and heading,
    ``sensor_height`` m above the ground."""
    poses = np.zeros((len(ego.boxes), 4))
    poses[:, 0], poses[:, 1], poses[:, 3] = ego.boxes[:, 0], ego.boxes[:, 1], ego.boxes[:, 6]
    poses[:, 2] = ground.height(poses[:, 0], poses[:, 1]) + sensor_height
    return poses
