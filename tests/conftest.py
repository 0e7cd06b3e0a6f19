"""Shared test fixtures."""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from mcstn.geometry.occlusion import SeenShape

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
KITTI_SHARED = SHARED / "data" / "kitti_tracking"

os.environ.setdefault("OMP_NUM_THREADS", "1")


@pytest.fixture
def kitti_shared_root() -> Path:
    """The real KITTI tracking labels/calib in ../shared (skips when absent)."""
    if not (KITTI_SHARED / "label_02").is_dir():
        pytest.skip("../shared/data/kitti_tracking is not present")
    return KITTI_SHARED


@pytest.fixture(scope="session")
def repo_script():
    """The loader of the repository's scripts/ files by module name:
    ``repo_script("choose_defaults")`` imports scripts/choose_defaults.py."""

    def load(name: str):
        sys.path.insert(0, str(REPO / "scripts"))
        try:
            return importlib.import_module(name)
        finally:
            sys.path.pop(0)

    return load


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


@pytest.fixture
def seen_car() -> SeenShape:
    """A car's points seen from its +y side: its +y face and roof, in its box frame."""
    rng = np.random.default_rng(7)
    n = 300
    side = np.column_stack([rng.uniform(-2, 2, n), np.full(n, 0.85), rng.uniform(-0.5, 0.7, n)])
    roof = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-0.8, 0.8, n), np.full(n, 0.7)])
    points = np.column_stack([np.vstack([side, roof]), np.full(2 * n, 0.2)]).astype(np.float32)
    return SeenShape(points, np.array([1.8, 4.2, 1.5]), sensor_side=(1.0, 1.0))
