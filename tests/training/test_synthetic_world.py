"""Training on the project's synthetic LiDAR world (ray-cast scans, reduced resolution)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcstn.config import load_experiment
from mcstn.data.kitti import KittiTracking
from mcstn.samples.cache import CropCache
from mcstn.samples.dataset import SampleDataset
from mcstn.samples.settings import SampleSettings
from mcstn.training.trainer import Trainer

synthetic = pytest.importorskip("mcstn.simulator")


@pytest.fixture(scope="module")
def synthetic_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("synthetic")
    sensor = synthetic.LidarSensor(n_azimuth=500)  # a quarter of the default columns
    synthetic.generate_world(root, scenes=2, frames=6, seed=0, classes=("Car",), sensor=sensor)
    return root


def test_cache_equals_scans_on_raycast_world(synthetic_root, tmp_path):
    cfg = load_experiment(None, [f"data.root={synthetic_root}"])
    data = KittiTracking(synthetic_root, split="0", category="Car")
    settings = SampleSettings.from_config(cfg)
    cache = CropCache(tmp_path, settings, "synthetic")
    assert cache.build(data, data.tracklets) == len(data.tracklets) > 0
    direct = SampleDataset(data, data.tracklets, settings, seed=1)
    cached = SampleDataset(data, data.tracklets, settings, seed=1, cache=cache)
    stored = sum(len(cache.frames(t).data) for t in data.tracklets)
    full = sum(len(data.load_points(t, i)) for t in data.tracklets for i in range(len(t)))
    assert stored < 0.5 * full  # the cache keeps only the neighbourhood of each object
    for i in range(0, len(direct), 7):
        a, b = direct[(0, i)], cached[(0, i)]
        assert a["skipped"] == b["skipped"]
        if not a["skipped"]:
            np.testing.assert_array_equal(a["search"], b["search"])
            np.testing.assert_array_equal(a["template"], b["template"])


def test_train_one_epoch_on_synthetic_world(synthetic_root, make_overrides, tmp_path):
    overrides = make_overrides(
        tmp_path, "train.epochs=1", "train.max_steps_per_epoch=2", f"data.root={synthetic_root}"
    )
    cfg = load_experiment(None, overrides)
    history = Trainer(cfg).fit()
    row = history[0]
    assert row["train_samples"] + row["skipped"] == 16
    assert math.isfinite(row["train_loss"]) and math.isfinite(row["val_loss"])
    assert 0.0 <= row["val_success"] <= 100.0 and 0.0 <= row["val_precision"] <= 100.0
