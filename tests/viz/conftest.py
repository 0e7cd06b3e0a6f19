"""A tiny random-weights checkpoint and folders of scans for the recording tests."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mcstn.config import ExperimentConfig, ModelConfig
from mcstn.data.scans import write_bin
from mcstn.model import MCSTN
from mcstn.model.checkpoints import save_weights


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    """Weights file of a small MCSTN (random weights: only the plumbing is under test)."""
    cfg = ExperimentConfig()
    cfg.model = ModelConfig(
        point_channels=(16, 32), num_heads=4, search_points=64, template_points=32
    )
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("weights") / "tiny.pt"
    save_weights(MCSTN(cfg.model), cfg, path)
    return path


@pytest.fixture
def scan_folder(tmp_path, rng):
    """Four .bin scans of a box-shaped object moving along x over a ground plane of 30,000
    points, and the object's first box."""
    box = np.array([10.0, -3.0, -0.9, 1.7, 4.0, 1.5, 0.1])
    folder = tmp_path / "scans"
    for i in range(4):
        centre = box[:3] + [0.5 * i, 0.05 * i, 0]
        obj = centre + rng.uniform(-0.5, 0.5, (300, 3)) * [4.0, 1.7, 1.5]
        ground = np.column_stack(
            [rng.uniform(0, 30, 30_000), rng.uniform(-10, 10, 30_000), np.full(30_000, -1.7)]
        )
        write_bin(folder / f"{i:06d}.bin", np.concatenate([obj, ground]))
    return folder, box
