"""A small in-memory tracking dataset: box-shaped objects moving on a plane, with ground."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.config import ExperimentConfig, ModelConfig
from mcstn.data.tracklets import Tracklet


class ToyDataset:
    """Objects sampled on their box surfaces plus a noisy ground plane (sensor frame, m)."""

    name = "toy"

    def __init__(self, num_tracklets: int = 5, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.tracklets = []
        self._points = {}
        for k in range(num_tracklets):
            length = int(rng.integers(6, 14))
            start = np.array([rng.uniform(5, 20), rng.uniform(-5, 5), -0.9])
            velocity = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.3, 0.3), 0.0])
            yaw = float(np.arctan2(velocity[1], velocity[0]))
            size = np.array([1.7, 4.0, 1.5])
            boxes = np.array(
                [np.concatenate([start + i * velocity, size, [yaw]]) for i in range(length)]
            )
            tracklet = Tracklet("toy", k, k, "Car", list(range(length)), boxes)
            self.tracklets.append(tracklet)
            for i, box in enumerate(boxes):
                self._points[(k, i)] = self._scan(box, rng)

    @staticmethod
    def _scan(box: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        local = rng.uniform(-0.5, 0.5, size=(400, 3)) * np.array([box[4], box[3], box[5]])
        face = rng.integers(0, 3, size=400)
        local[np.arange(400), face] = (
            np.sign(local[np.arange(400), face]) * 0.5 * np.array([box[4], box[3], box[5]])[face]
        )
        c, s = np.cos(box[6]), np.sin(box[6])
        xyz = (
            np.stack(
                [c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1], local[:, 2]],
                1,
            )
            + box[:3]
        )
        ground = np.column_stack(
            [rng.uniform(-10, 40, 3000), rng.uniform(-15, 15, 3000), rng.normal(-1.73, 0.02, 3000)]
        )
        points = np.concatenate([xyz, ground])
        return np.column_stack([points, np.zeros(len(points))]).astype(np.float32)

    def load_points(self, tracklet, index):
        return self._points[(int(tracklet.scene), index)].copy()


@pytest.fixture
def toy_dataset() -> ToyDataset:
    return ToyDataset()


@pytest.fixture
def tiny_config() -> ExperimentConfig:
    cfg = ExperimentConfig()
    cfg.model = ModelConfig(
        point_channels=(16, 32), num_heads=4, search_points=128, template_points=64
    )
    return cfg
