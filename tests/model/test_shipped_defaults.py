"""Test-time tracker settings recorded beside the shipped weights (``models.json``)."""

from __future__ import annotations

import json
import shutil

from mcstn.model.checkpoints import (
    load_network,
    pretrained_models,
    pretrained_path,
    shipped_tracker_defaults,
)


def test_shipped_settings_apply_to_the_shipped_file_only(tmp_path):
    entry = pretrained_models()["synthetic-car"]
    assert entry["tracker"]["calibration"] is True
    expected = [f"tracker.{k}={json.dumps(v)}" for k, v in entry["tracker"].items()]
    assert shipped_tracker_defaults(pretrained_path("synthetic-car")) == expected
    _, cfg = load_network("synthetic-car")
    assert cfg.tracker.calibration and cfg.tracker.calibration_min_points == 40
    copy = shutil.copy(pretrained_path("synthetic-car"), tmp_path / "car.pt")
    assert shipped_tracker_defaults(copy) == []
    _, plain = load_network(copy)
    assert plain.tracker.calibration is False  # what the file itself stores


def test_a_run_overrides_the_shipped_settings():
    _, cfg = load_network("synthetic-car", overrides=["tracker.calibration=false"])
    assert cfg.tracker.calibration is False


def test_shipped_configs_and_weights_agree_per_class():
    """Calibration on for cars, off for pedestrians, refinement and the height prior on for
    both, in the configs and beside the weights."""
    from pathlib import Path

    from mcstn.config import load_experiment

    configs = Path(__file__).resolve().parents[2] / "configs"
    for config, weights, calibrated in (
        ("synthetic_car", "synthetic-car", True),
        ("synthetic_pedestrian", "synthetic-pedestrian", False),
    ):
        run = load_experiment(configs / f"{config}.yaml").tracker
        _, shipped = load_network(weights)
        assert run.calibration is shipped.tracker.calibration is calibrated
        assert run.lost_score == shipped.tracker.lost_score > 0
        fields = (
            "registration_below_score",
            "registration_compare_points",
            "refinement_min_points",
            "refinement_clearance_m",
            "on_no_points",
            "climb_step_m",
            "climb_grade",
        )
        for field in fields:
            assert getattr(run, field) == getattr(shipped.tracker, field)
        assert run.registration_below_score > 0  # registration beside the network (§3.6)
        assert (run.registration_compare_points > 0) is calibrated  # compared: cars only
        assert run.refinement_min_points > 0  # refinement by the first scan's points (§3.7)
        assert run.climb_step_m >= 0 and run.climb_grade > 0  # the height prior (§3.9)
