"""Small synthetic worlds shared by the simulator tests (built once per session)."""

from __future__ import annotations

import pytest

from mcstn.simulator import LidarSensor, generate_world


@pytest.fixture(scope="session")
def small_sensor() -> LidarSensor:
    return LidarSensor(n_azimuth=300)


@pytest.fixture(scope="session")
def modest_world(tmp_path_factory, small_sensor):
    """2 scenes x 120 frames (seed 6), reduced azimuth resolution: (root, stats)."""
    root = tmp_path_factory.mktemp("synth_modest")
    stats = generate_world(root, scenes=2, frames=120, seed=6, sensor=small_sensor)
    return root, stats
