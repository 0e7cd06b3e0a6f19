"""An in-memory tracking world and the default sample settings, shared by the samples tests."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.config import ExperimentConfig
from mcstn.data.tracklets import Tracklet
from mcstn.geometry.boxes import points_from_box_frame
from mcstn.samples.settings import SampleSettings


class FakeWorld:
    """In-memory tracking dataset: box-surface points of each object plus ground clutter."""

    name = "fake"

    def __init__(self, tracklets: list[Tracklet], points_per_object: int = 400) -> None:
        self.tracklets = tracklets
        self.points_per_object = points_per_object
        self.reads = 0

    def load_points(self, tracklet: Tracklet, index: int) -> np.ndarray:
        self.reads += 1
        frame = tracklet.frames[index]
        rng = np.random.default_rng([int(tracklet.scene), frame])
        parts = [np.c_[rng.uniform(-25, 25, (3000, 2)), np.full(3000, -1.7)]]
        for t in self.tracklets:
            if t.scene != tracklet.scene or frame not in t.frames:
                continue
            box = t.boxes[t.frames.index(frame)]
            local = rng.uniform(-0.5, 0.5, (self.points_per_object, 3)) * box[[4, 3, 5]]
            axis = rng.integers(0, 3, self.points_per_object)
            local[np.arange(len(local)), axis] = np.sign(local[np.arange(len(local)), axis]) * (
                box[[4, 3, 5]][axis] / 2 * 0.98
            )
            parts.append(points_from_box_frame(local, box))
        xyz = np.concatenate(parts).astype(np.float32)
        return np.c_[xyz, np.zeros(len(xyz), np.float32)]


def line_tracklet(scene: int, track: int, start: np.ndarray, n: int, step=(0.5, 0.1)) -> Tracklet:
    boxes = np.repeat(start[None], n, axis=0).astype(np.float64)
    boxes[:, 0] += np.arange(n) * step[0]
    boxes[:, 1] += np.arange(n) * step[1]
    boxes[:, 6] += np.arange(n) * 0.02
    return Tracklet("fake", scene, track, "Car", list(range(n)), boxes)


@pytest.fixture
def settings() -> SampleSettings:
    cfg = ExperimentConfig()
    return SampleSettings.from_config(cfg)


@pytest.fixture
def world() -> FakeWorld:
    a = line_tracklet(0, 1, np.array([5.0, 2.0, -0.95, 1.8, 4.0, 1.5, 0.2]), 6)
    b = line_tracklet(0, 2, np.array([-6.0, -3.0, -0.85, 0.6, 0.8, 1.7, 1.0]), 5, (0.2, 0.1))
    c = line_tracklet(1, 1, np.array([10.0, 0.0, -0.95, 1.8, 4.0, 1.5, -0.5]), 4)
    return FakeWorld([a, b, c])


@pytest.fixture(name="fake_world")
def fake_world_class() -> type[FakeWorld]:
    """The :class:`FakeWorld` class, for tests that build their own world."""
    return FakeWorld


@pytest.fixture(name="line_tracklet")
def line_tracklet_factory():
    """:func:`line_tracklet`, for tests that build their own tracklets."""
    return line_tracklet
