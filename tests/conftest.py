"""Shared test fixtures."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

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


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)
