"""The shipped weights' test-time defaults: one source, the tracker section of the shipped
config each ``models.json`` entry names (design §3.2)."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import pytest
import torch

from mcstn.config import load_experiment
from mcstn.errors import CheckpointError
from mcstn.model.checkpoints import (
    config_from_checkpoint,
    load_checkpoint,
    load_network,
    pretrained_models,
    pretrained_path,
    shipped_defaults,
)

REPO = Path(__file__).resolve().parents[2]


def test_shipped_settings_apply_to_the_shipped_file_only(tmp_path):
    entry = pretrained_models()["synthetic-car"]
    # stage 3 (real mined pairs) builds on stage 2's config and its tracker section
    assert entry["config"] == "synthetic_car_mined" and "tracker" not in entry
    defaults = shipped_defaults(pretrained_path("synthetic-car"))
    # the size-normalised stage 3 turns stage 2's calibration off (docs/real-lidar.md)
    assert "tracker.calibration.enabled=false" in defaults
    assert "tracker.refinement.enabled=true" in defaults
    _, cfg = load_network("synthetic-car")
    assert cfg.tracker == load_experiment("synthetic_car_mined").tracker  # the whole section
    # design §1.1: trained with the height scaled, run with it unscaled up to 1.8 m
    assert (cfg.model.scale_height, cfg.model.max_height) == (False, 1.8)
    assert defaults[:2] == ["model.max_height=1.8", "model.scale_height=false"]
    _, pedestrian = load_network("synthetic-pedestrian")
    assert pedestrian.model.reference_length == 0 and pedestrian.model.max_height == 0
    copy = shutil.copy(pretrained_path("synthetic-car"), tmp_path / "car.pt")
    assert shipped_defaults(copy) == []
    _, plain = load_network(copy)  # what the file itself stores: its training run's section
    stored = config_from_checkpoint(load_checkpoint(copy))
    assert plain.tracker == stored.tracker


def test_a_run_overrides_the_shipped_settings():
    _, cfg = load_network("synthetic-car", overrides=["tracker.calibration.enabled=true"])
    assert cfg.tracker.calibration.enabled is True
    _, alone = load_network("synthetic-car", overrides=["tracker.network_only=true"])
    assert alone.tracker.network_only and alone.tracker.refinement.enabled


def test_each_class_says_what_it_uses():
    """Cars: calibration, refinement of dense cars (the shipped stage 3 with its jump check and
    the hold; a lost registration step moves with the car's motion in the world),
    registration beside (low scores, sparse cars compared), the height prior. Pedestrians: no
    calibration, the last box on empty regions, refinement hips and up, registration on low
    scores only with its lost steps moving by the person's motion in the world, the height
    prior."""
    car = load_experiment("synthetic_car").tracker
    pedestrian = load_experiment("synthetic_pedestrian").tracker
    assert car.calibration.enabled and not pedestrian.calibration.enabled
    # stage 3: calibration off, refinement's jump check on (design §3.7), the hold (§3.11),
    # a lost registration step still in the world or moving by the car's world motion (§3.6)
    shipped_car = load_experiment("synthetic_car_mined").tracker
    assert shipped_car == dataclasses.replace(
        car,
        calibration=dataclasses.replace(car.calibration, enabled=False),
        refinement=dataclasses.replace(car.refinement, jump_m=0.5, jump_ratio=1.05),
        hold=dataclasses.replace(
            car.hold,
            enabled=True,
            window=50,
            centre="first",
            still_m=0.6,
            hold_m=0.05,
            yaw_rad=0.05,
        ),
        registration=dataclasses.replace(
            car.registration, lost_motion="world", lost_window=10, lost_still_speed=0.2
        ),
    )
    assert car.registration.lost_motion == "carry"
    assert (pedestrian.registration.lost_motion, pedestrian.registration.lost_still_speed) == (
        "world",
        0.1,
    )
    assert not car.hold.enabled and not pedestrian.hold.enabled
    assert pedestrian.refinement.jump_m == 0.0  # no gain on the pedestrians' worlds
    assert not car.empty_search.enabled and pedestrian.empty_search.enabled
    assert car.registration.compare_sparse and not pedestrian.registration.compare_sparse
    for tracker in (car, pedestrian):
        assert tracker.refinement.enabled and tracker.registration.enabled
        assert tracker.height_prior.enabled and tracker.lost.min_score > 0
        assert not tracker.adaptation.enabled and not tracker.registration_alone.enabled
    assert (car.dense_points, pedestrian.dense_points) == (20, 10)
    assert pedestrian.refinement.clearance_m == 0.6
    # registration's box below the network's score 0.4 for both (pedestrians: chosen on
    # their three worlds, 0.2-0.6 tried)
    assert car.registration.below_score == pedestrian.registration.below_score == 0.4
    for name in ("synthetic_car", "synthetic_pedestrian"):  # every stage named in the file
        text = (REPO / "configs" / f"{name}.yaml").read_text()
        for stage in ("registration_alone", "empty_search", "adaptation", "hold", "calibration"):
            assert f"  {stage}:" in text
        for stage in ("refinement", "registration", "height_prior"):
            assert f"  {stage}:" in text


def test_shipping_weights_keeps_the_entry_that_names_the_defaults(
    tmp_path, monkeypatch, repo_script
):
    """scripts/ship_weights.py rewrites an entry: its ``config`` is kept."""
    ship_weights = repo_script("ship_weights")
    weights = tmp_path / "weights"
    weights.mkdir()
    registry = {"synthetic-car": dict(pretrained_models()["synthetic-car"])}
    (weights / "models.json").write_text(json.dumps(registry))
    monkeypatch.setattr(ship_weights, "WEIGHTS", weights)
    assert ship_weights.main([str(pretrained_path("synthetic-car")), "synthetic-car"]) == 0
    entry = json.loads((weights / "models.json").read_text())["synthetic-car"]
    assert entry["config"] == "synthetic_car_mined" and (weights / "synthetic-car.pt").is_file()


def test_shipping_a_weights_file_again_keeps_its_epoch_and_metric(
    tmp_path, monkeypatch, repo_script
):
    """A shipped file shipped again: the same weights, and the epoch and validation metric of
    the run it came from (a weights file keeps them in its meta, not where a checkpoint
    does)."""
    ship_weights = repo_script("ship_weights")
    weights = tmp_path / "weights"
    weights.mkdir()
    monkeypatch.setattr(ship_weights, "WEIGHTS", weights)
    source = pretrained_path("synthetic-car")
    assert ship_weights.main([str(source), "synthetic-car"]) == 0
    shipped, original = load_checkpoint(weights / "synthetic-car.pt"), load_checkpoint(source)
    assert original["meta"]["epoch"] > 0 and original["meta"]["best"] is not None
    assert shipped["meta"] == original["meta"] and shipped["config"] == original["config"]
    for key, value in original["state_dict"].items():
        assert torch.equal(shipped["state_dict"][key], value), key
    entry = json.loads((weights / "models.json").read_text())["synthetic-car"]
    assert (entry["epoch"], entry["best_val"]) == (
        original["meta"]["epoch"],
        original["meta"]["best"],
    )


def test_an_entrys_model_defaults_apply_when_its_weights_load(tmp_path, monkeypatch, repo_script):
    """``ship_weights.py --set model.scale_height=false``: the entry's test-time model
    defaults, applied by ``load_network`` as the tracker's are, the weights file unchanged, a
    run's own ``--set`` over them; a field the network fixes is refused by both."""
    from mcstn.model import checkpoints

    ship_weights = repo_script("ship_weights")
    weights = tmp_path / "weights"
    weights.mkdir()
    monkeypatch.setattr(ship_weights, "WEIGHTS", weights)
    source = pretrained_path("synthetic-car")
    argv = [str(source), "synthetic-car", "--config", "synthetic_car_mined"]
    sets = ["--set", "model.scale_height=false", "--set", "model.max_height=1.8"]
    assert ship_weights.main(argv + sets) == 0
    registry = json.loads((weights / "models.json").read_text())
    assert registry["synthetic-car"]["model"] == {"scale_height": False, "max_height": 1.8}
    assert ship_weights.main(argv) == 0  # shipped again without --set: the entry's kept
    assert json.loads((weights / "models.json").read_text()) == registry
    with pytest.raises(SystemExit, match="reference_length"):
        ship_weights.main(argv + ["--set", "model.reference_length=4"])

    monkeypatch.setattr(checkpoints, "pretrained_models", lambda: registry)
    monkeypatch.setattr(checkpoints, "pretrained_path", lambda name: weights / f"{name}.pt")
    defaults = checkpoints.shipped_defaults(weights / "synthetic-car.pt")
    assert defaults[:2] == ["model.max_height=1.8", "model.scale_height=false"]
    _, cfg = checkpoints.load_network(weights / "synthetic-car.pt")
    assert (cfg.model.scale_height, cfg.model.max_height) == (False, 1.8)
    assert cfg.tracker == load_experiment("synthetic_car_mined").tracker
    _, mine = checkpoints.load_network(
        weights / "synthetic-car.pt", overrides=["model.scale_height=true"]
    )
    assert mine.model.scale_height is True and mine.model.max_height == 1.8
    stored = load_checkpoint(weights / "synthetic-car.pt")
    assert "scale_height" not in stored["config"]["model"]  # the file is the training run's
    registry["synthetic-car"]["model"] = {"num_heads": 2}
    with pytest.raises(CheckpointError, match="model.num_heads is not a test-time field"):
        checkpoints.shipped_defaults(weights / "synthetic-car.pt")
