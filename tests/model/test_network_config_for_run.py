"""Which config fields a run may change when it loads a trained network
(:func:`mcstn.model.checkpoints.network_config_for_run`)."""

from __future__ import annotations

import pytest

from mcstn.config import ExperimentConfig, ModelConfig, load_experiment, override_keys
from mcstn.errors import ConfigError
from mcstn.model.checkpoints import TEST_TIME_MODEL_FIELDS, network_config_for_run

NETWORK = ExperimentConfig(model=ModelConfig(point_channels=(16, 32), num_heads=4))


def _run(*sets: str) -> ExperimentConfig:
    return network_config_for_run(NETWORK, load_experiment(None, sets), override_keys(sets), "n")


def test_a_field_the_network_fixes_is_refused_by_name():
    with pytest.raises(ConfigError, match=r"model\.num_heads: the network has 4, .* 8") as info:
        _run("model.num_heads=8")
    assert "n:" in str(info.value) and "search_points" in str(info.value)  # what may change
    with pytest.raises(ConfigError, match=r"model\.loss\.z_weight"):
        _run("model.loss.z_weight=3")
    with pytest.raises(ConfigError, match=r"model\.point_channels"):
        _run("model.point_channels=[8, 32]")


def test_setting_a_fixed_field_to_the_networks_value_is_no_change():
    cfg = _run("model.num_heads=4", "model.point_channels=[16, 32]")
    assert cfg.model == NETWORK.model


def test_test_time_fields_and_sections_are_the_runs():
    cfg = _run(
        "model.search_points=48",
        "model.template_points=24",
        "model.legacy_clamp=true",
        "tracker.search_margin_xy=1.5",
        "eval.iou_mode=legacy",
        "data.category=Van",
    )
    assert (cfg.model.search_points, cfg.model.template_points) == (48, 24)
    assert cfg.model.legacy_clamp and cfg.model.num_heads == 4
    assert cfg.tracker.search_margin_xy == 1.5 and cfg.eval.iou_mode == "legacy"
    assert cfg.data.category == "Van"


def test_the_files_model_section_is_the_networks_without_overrides():
    run = load_experiment(None, ["model.num_heads=2", "model.search_points=48"])
    cfg = network_config_for_run(NETWORK, run, [], "n")  # a file's values, not --set
    assert cfg.model.num_heads == 4 and cfg.model.point_channels == (16, 32)
    assert cfg.model.search_points == NETWORK.model.search_points  # the network's points
    assert cfg.model.legacy_clamp == run.model.legacy_clamp  # design §3: the run's switch
    assert "legacy_clamp" in TEST_TIME_MODEL_FIELDS


def test_a_whole_model_section_compares_every_fixed_field():
    run = load_experiment(None, ["model.num_heads=4", "model.point_channels=[16, 32]"])
    run.model.search_points = 48
    cfg = network_config_for_run(NETWORK, run, ["model"], "n")
    assert cfg.model.search_points == 48
    with pytest.raises(ConfigError, match=r"model\.num_heads"):
        network_config_for_run(NETWORK, load_experiment(None), ["model"], "n")


def test_scale_height_is_a_test_time_field():
    """Design §1.1: a run may look at weights trained with the height scaled with it unscaled
    (or the other way); without ``--set`` it is the network's. ``reference_length`` stays
    fixed."""
    assert {"scale_height", "max_height"} <= set(TEST_TIME_MODEL_FIELDS)
    flat = ExperimentConfig(model=ModelConfig(reference_length=3.9, scale_height=False))
    run = load_experiment(None, ["model.scale_height=true"])
    assert network_config_for_run(flat, run, ["model.scale_height"], "n").model.scale_height
    run = load_experiment(None, ["model.max_height=1.8"])
    assert network_config_for_run(flat, run, ["model.max_height"], "n").model.max_height == 1.8
    assert not network_config_for_run(flat, load_experiment(None), [], "n").model.scale_height
    with pytest.raises(ConfigError, match=r"model\.reference_length"):
        network_config_for_run(flat, load_experiment(None, ["model.reference_length=4"]),
                               ["model.reference_length"], "n")  # fmt: skip
