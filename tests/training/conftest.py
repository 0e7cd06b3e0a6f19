"""A tiny KITTI-format world on disk and a tiny experiment config for the training tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mcstn.config import ExperimentConfig, load_experiment

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "configs"
FRAMES = 8  # frames per scene
TINY_MODEL = [
    "model.point_channels=[16, 32]",
    "model.num_heads=4",
    "model.search_points=256",
    "model.template_points=128",
]


def _object_points(box: np.ndarray, rng: np.random.Generator, n: int = 400) -> np.ndarray:
    """Points on the faces of ``box`` (sensor frame, metres)."""
    size = np.array([box[4], box[3], box[5]])
    local = rng.uniform(-0.5, 0.5, size=(n, 3)) * size
    face = rng.integers(0, 3, size=n)
    rows = np.arange(n)
    local[rows, face] = np.sign(local[rows, face]) * 0.5 * size[face]
    c, s = np.cos(box[6]), np.sin(box[6])
    x = c * local[:, 0] - s * local[:, 1] + box[0]
    y = s * local[:, 0] + c * local[:, 1] + box[1]
    return np.stack([x, y, local[:, 2] + box[2]], 1)


def write_line_world(root: Path, scenes: int = 3, frames: int = FRAMES, seed: int = 0) -> Path:
    """KITTI tracking tree: per scene two cars moving on straight lines over a ground plane."""
    from mcstn.data.calibration import KittiCalibration
    from mcstn.data.labels import label_from_box, write_labels
    from mcstn.data.scans import write_bin

    rng = np.random.default_rng(seed)
    calib = KittiCalibration.default()
    for scene in range(scenes):
        (root / "calib").mkdir(parents=True, exist_ok=True)
        calib.write(root / "calib" / f"{scene:04d}.txt")
        tracks = []
        for _ in range(2):
            start = np.array([rng.uniform(6, 18), rng.uniform(-5, 5), -0.95])
            velocity = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.3, 0.3), 0.0])
            yaw = float(np.arctan2(velocity[1], velocity[0]))
            tracks.append((start, velocity, yaw))
        labels = []
        for frame in range(frames):
            parts = [
                np.column_stack(
                    [
                        rng.uniform(-5, 35, 4000),
                        rng.uniform(-15, 15, 4000),
                        rng.normal(-1.73, 0.02, 4000),
                    ]
                )
            ]
            for track_id, (start, velocity, yaw) in enumerate(tracks):
                box = np.concatenate([start + frame * velocity, [1.7, 4.0, 1.5], [yaw]])
                parts.append(_object_points(box, rng))
                labels.append(label_from_box(box, calib, frame, track_id, "Car"))
            xyz = np.concatenate(parts)
            points = np.column_stack([xyz, np.zeros(len(xyz))]).astype(np.float32)
            write_bin(root / "velodyne" / f"{scene:04d}" / f"{frame:06d}.bin", points)
        write_labels(root / "label_02" / f"{scene:04d}.txt", labels)
    return root


@pytest.fixture(scope="session")
def kitti_world(tmp_path_factory) -> Path:
    """Scenes 0 (train), 1 (val), 2 (test) of a tiny world, two cars × 8 frames each."""
    return write_line_world(tmp_path_factory.mktemp("world"))


def tiny_overrides(root: Path, out_dir: Path, *extra: str) -> list[str]:
    return [
        *TINY_MODEL,
        f"data.root={root}",
        "data.train_split='0'",
        "data.val_split='1'",
        "data.test_split='2'",
        "samples.candidates_per_frame=4",
        "train.batch_size=8",
        "train.epochs=2",
        "train.threads=1",
        "train.workers=0",
        f"train.out_dir={out_dir}",
        "train.val_tracklets=1",
        "train.val_samples=16",
        "train.checkpoint_every_steps=null",
        "train.log_every_s=1000",
        *extra,
    ]


def tiny_config(root: Path, out_dir: Path, *extra: str) -> ExperimentConfig:
    """configs/synthetic_car_base.yaml with a tiny model on the tiny world (7 batches / epoch)."""
    return load_experiment(
        CONFIGS / "synthetic_car_base.yaml", tiny_overrides(root, out_dir, *extra)
    )


@pytest.fixture(scope="session")
def make_config(kitti_world):
    """``make_config(out_dir, *overrides)`` -> tiny ExperimentConfig on ``kitti_world``."""
    return lambda out_dir, *extra: tiny_config(kitti_world, out_dir, *extra)


@pytest.fixture(scope="session")
def make_overrides(kitti_world):
    """``make_overrides(out_dir, *extra)`` -> the ``--set`` list of :func:`tiny_config`."""
    return lambda out_dir, *extra: tiny_overrides(kitti_world, out_dir, *extra)
