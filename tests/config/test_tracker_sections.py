"""The tracker section: one nested section per test-time stage (design §3.2), the flat keys of
earlier releases refused with the new key named, and stored configs of those releases read as
they were meant."""

from __future__ import annotations

import pytest

from mcstn.config import ExperimentConfig, from_dict, load_config
from mcstn.config.schema import RENAMED_TRACKER_KEYS
from mcstn.config.upgrade import upgrade_config, upgrade_tracker_section
from mcstn.errors import ConfigError


def test_every_stage_is_off_by_default():
    tracker = ExperimentConfig().tracker
    for name in ("registration_alone", "empty_search", "adaptation", "calibration"):
        assert getattr(tracker, name).enabled is False
    for name in ("refinement", "registration", "height_prior"):
        assert getattr(tracker, name).enabled is False
    assert tracker.network_only is False


@pytest.mark.parametrize("key", sorted(RENAMED_TRACKER_KEYS))
def test_an_old_flat_key_names_its_replacement(tmp_path, key):
    path = tmp_path / "old.yaml"
    path.write_text(f"tracker:\n  {key}: 1\n")
    with pytest.raises(ConfigError, match=rf"tracker\.{key} was replaced: use tracker\."):
        load_config(ExperimentConfig, path)
    with pytest.raises(ConfigError, match=rf"tracker\.{key} was replaced"):
        load_config(ExperimentConfig, None, [f"tracker.{key}=1"])


def test_a_section_written_as_a_switch_says_how_to_write_it():
    with pytest.raises(ConfigError, match=r"tracker\.calibration is a section now: write "):
        load_config(ExperimentConfig, None, ["tracker.calibration=true"])


OLD_CAR = {  # the shipped car's test-time settings of the release before the pipeline
    "calibration": True,
    "calibration_min_points": 40,
    "lost_score": 0.59,
    "registration_below_score": 0.4,
    "registration_compare_points": 20,
    "refinement_min_points": 20,
    "climb_step_m": 0.01,
    "climb_grade": 0.03,
    "on_no_points": "network",
    "adaptation_steps": 0,
    "registration_below_points": 0,
    "crop_scale": 1.25,
}


def test_a_stored_flat_section_is_read_as_it_was_meant():
    tracker = from_dict(ExperimentConfig, upgrade_config({"tracker": OLD_CAR})).tracker
    assert tracker.calibration.enabled and tracker.calibration.min_points == 40
    assert tracker.lost.min_score == 0.59 and tracker.dense_points == 20
    assert tracker.registration.enabled and tracker.registration.below_score == 0.4
    assert tracker.registration.compare_sparse and tracker.refinement.enabled
    assert tracker.height_prior.enabled and tracker.height_prior.step_m == 0.01
    assert not tracker.empty_search.enabled and not tracker.adaptation.enabled
    assert not tracker.registration_alone.enabled and tracker.crop_scale == 1.25


def test_old_offs_stay_off_and_policies_carry_over():
    old = {"climb_step_m": -1.0, "on_no_points": "constant_velocity", "adaptation_steps": 7}
    tracker = from_dict(ExperimentConfig, upgrade_config({"tracker": old})).tracker
    assert not tracker.height_prior.enabled
    assert tracker.empty_search.enabled and tracker.empty_search.fallback == "constant_velocity"
    assert tracker.adaptation.enabled and tracker.adaptation.steps == 7
    assert not tracker.registration.enabled and not tracker.refinement.enabled


def test_a_nested_section_is_left_as_it_is():
    nested = {"dense_points": 7, "calibration": {"enabled": True}}
    assert upgrade_tracker_section(nested) == nested
