"""The crop numbers are read from the configs in one place, for samples and tracker alike."""

from __future__ import annotations

from mcstn.config import ExperimentConfig
from mcstn.geometry.crops import CropSettings
from mcstn.samples.settings import SampleSettings, crop_settings
from mcstn.tracking.state import crop_settings as tracker_crop_settings


def test_samples_and_tracker_crop_alike():
    cfg = ExperimentConfig()
    cfg.tracker.crop_scale, cfg.tracker.search_margin_xy = 1.5, 2.5
    cfg.tracker.search_margin_z = 0.75
    crop = crop_settings(cfg.tracker, cfg.model)
    assert crop == CropSettings(1.5, 2.5, 0.75, tuple(cfg.model.cube))
    assert SampleSettings.from_config(cfg).crop == crop
    assert tracker_crop_settings(cfg.tracker, cfg.model) == crop
