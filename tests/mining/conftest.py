"""A hand-built posed sequence for the mining tests: a flat road, three parked cars (boxes of
points with a gap under the body), a wall, a moving car, a car that drives in and stops for
the second half, and a sensor driving past them. Each scan keeps only the points a LiDAR
would see (the nearest in each 1 degree direction), so free space is consistent."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from mcstn.data.poses import planar_poses, relative_to_first, transform_points

SENSOR_HEIGHT = 1.73  # m above the road
# parked cars, world frame: x, y, z (centre), w, l, h, yaw; the road is z = 0
CARS = np.array(
    [
        [12.0, -4.5, 0.80, 1.70, 4.20, 1.50, 0.05],
        [19.0, -4.6, 0.85, 1.80, 4.50, 1.60, -0.03],
        [16.0, 5.0, 0.75, 1.65, 3.90, 1.40, np.pi / 2 + 0.3],
    ]
)


STOPPER = np.array([27.0, 4.8, 0.8, 1.7, 4.3, 1.5, 0.0])  # where the late car stops


def visible(local: np.ndarray, cell_deg: float = 1.0, depth: float = 0.6) -> np.ndarray:
    """The points (N, 3) of a sensor frame that a LiDAR sees: within ``depth`` m of the
    nearest point in their ``cell_deg`` azimuth x elevation cell."""
    rng = np.linalg.norm(local, axis=1)
    az = np.floor(np.degrees(np.arctan2(local[:, 1], local[:, 0])) / cell_deg).astype(np.int64)
    el = np.floor(np.degrees(np.arcsin(local[:, 2] / rng)) / cell_deg).astype(np.int64)
    key = (az + 1000) * 1000 + el + 500
    _, inverse = np.unique(key, return_inverse=True)
    nearest = np.full(inverse.max() + 1, np.inf)
    np.minimum.at(nearest, inverse, rng)
    return local[rng <= nearest[inverse] + depth]


@dataclass
class Sequence:
    scans: list  # (N, 3) float32 per scan, sensor frame
    poses: np.ndarray  # (T, 4, 4) scan i's sensor frame into scan 0's
    cars: np.ndarray  # (3, 7) the parked cars in scan 0's sensor frame
    stopper: np.ndarray  # (7,) where the late car stops, scan 0's sensor frame


def _car_points(box: np.ndarray, rng, n: int = 3000) -> np.ndarray:
    """Points on the sides and top of a car body 0.25 m above the road, inside ``box``."""
    w, length, h = box[3] - 0.1, box[4] - 0.1, box[5] - 0.05
    face = rng.integers(0, 5, n)
    u, v = rng.uniform(-0.5, 0.5, n), rng.uniform(0, 1, n)
    local = np.zeros((n, 3))
    local[:, 0] = np.where(
        face < 2, u * length, np.where(face < 4, np.sign(face - 2.5) * length / 2, u * length)
    )
    local[:, 1] = np.where(
        face < 2,
        np.where(face == 0, w / 2, -w / 2),
        np.where(face < 4, u * w, rng.uniform(-0.5, 0.5, n) * w),
    )
    local[:, 2] = np.where(face < 4, 0.25 + v * (h - 0.25), h)
    c, s = np.cos(box[6]), np.sin(box[6])
    out = np.column_stack(
        [c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1], local[:, 2]]
    )
    return out + [box[0], box[1], box[2] - box[5] / 2]


def make_sequence(n_scans: int = 15, step: float = 1.0, seed: int = 0) -> Sequence:
    """The sensor drives ``step`` m per scan along +x (with a slight turn) past the cars; the
    late car drives in along -x at 3 m per scan and stops at ``STOPPER`` from scan 8 on."""
    rng = np.random.default_rng(seed)
    road = np.column_stack(
        [rng.uniform(-20, 50, 60000), rng.uniform(-12, 12, 60000), np.zeros(60000)]
    )
    wall = np.column_stack(
        [rng.uniform(0, 30, 8000), np.full(8000, -8.0), rng.uniform(0, 3.0, 8000)]
    )
    static = np.concatenate([road, wall] + [_car_points(b, rng, 12000) for b in CARS])
    world_poses = planar_poses(
        np.column_stack(
            [
                np.arange(n_scans) * step,
                np.zeros(n_scans),
                np.full(n_scans, SENSOR_HEIGHT),
                np.linspace(0, 0.05, n_scans),
            ]
        )
    )
    mover = np.array([0.0, -1.5, 0.75, 1.7, 4.2, 1.5, 0.0])
    scans = []
    for t, pose in enumerate(world_poses):
        moving = _car_points(mover + [3.0 + 3 * t, 0, 0, 0, 0, 0, 0], rng, 1500)
        late = _car_points(STOPPER + [3.0 * max(8 - t, 0), 0, 0, 0, 0, 0, 0], rng, 12000)
        pts = np.concatenate([static, moving, late])
        pts = pts[rng.random(len(pts)) < 0.6]
        local = transform_points(np.linalg.inv(pose), pts) + rng.normal(0, 0.01, (len(pts), 3))
        scans.append(visible(local).astype(np.float32))
    cars = CARS.copy()
    cars[:, :3] = transform_points(np.linalg.inv(world_poses[0]), CARS[:, :3])
    stopper = STOPPER.copy()
    stopper[:3] = transform_points(np.linalg.inv(world_poses[0]), STOPPER[None, :3])[0]
    return Sequence(scans, relative_to_first(world_poses), cars, stopper)


@pytest.fixture(scope="session")
def sequence() -> Sequence:
    return make_sequence()
