"""Real pairs in training (training/real_pairs.py, design §4.5): mixed samples, validation on
the simulated worlds and the held-out real objects together, the starting weights as epoch 0,
exact resume, and clear errors."""

from __future__ import annotations

import json

import pytest

from mcstn.errors import DataError
from mcstn.model.checkpoints import load_checkpoint
from mcstn.samples.mixed import MixedSamples
from mcstn.training.trainer import Trainer

from .conftest import write_line_world
from .test_trainer import Crash, crash_at, step_losses


@pytest.fixture(scope="module")
def mined_tree(tmp_path_factory):
    """A KITTI tree standing in for a mined one: scene 0 of a line world, its two cars two
    objects of mined.json."""
    root = write_line_world(tmp_path_factory.mktemp("mined"), scenes=1, seed=7)
    (root / "mined.json").write_text(json.dumps({"track_objects": {"0": 0, "1": 1}}))
    return root


def real_overrides(tree, *extra):
    return [f"real_pairs.root={tree}", "real_pairs.val_objects=0.5", *extra]


def test_training_mixes_real_pairs_and_validates_on_both(make_config, mined_tree, tmp_path):
    cfg = make_config(tmp_path, *real_overrides(mined_tree, "train.epochs=1"))
    cfg.train.validate_start = True
    trainer = Trainer(cfg)
    history = trainer.fit()
    mixed = trainer.train_samples
    assert isinstance(mixed, MixedSamples) and mixed.n_real == round(0.5 * len(mixed))
    assert len(trainer.real_pairs.train) == len(trainer.real_pairs.val) == 1
    assert [row["epoch"] for row in history] == [0, 1]
    for row in history:
        for metric in ("success", "precision"):
            sim, real = row[f"val_{metric}_sim"], row[f"val_{metric}_real"]
            # one simulated validation world (scene 1) and the real set as one world
            assert row[f"val_{metric}"] == pytest.approx((sim + real) / 2)
    assert "train_loss" not in history[0] and history[1]["train_loss"] > 0
    best = load_checkpoint(tmp_path / "best.pt")
    expected = max(history, key=lambda r: r["val_success"])["epoch"]
    assert best["epoch"] == expected  # epoch 0 (the start) when no epoch beats it
    assert (tmp_path / "cache" / "real").is_dir()


def test_resume_with_real_pairs_repeats_losses_exactly(make_config, mined_tree, tmp_path):
    extra = real_overrides(mined_tree, "train.checkpoint_every_steps=3")
    whole = tmp_path / "whole"
    Trainer(make_config(whole, *extra), val_data=False).fit()
    cut = tmp_path / "cut"
    with pytest.raises(Crash):
        Trainer(make_config(cut, *extra), val_data=False, on_step=crash_at(5)).fit()
    Trainer(make_config(cut, *extra), val_data=False, resume=True).fit()
    assert step_losses(cut) == step_losses(whole)


def test_real_pairs_errors_say_what_is_wrong(make_config, mined_tree, kitti_world, tmp_path):
    with pytest.raises(DataError, match="no such folder"):
        Trainer(make_config(tmp_path, f"real_pairs.root={tmp_path / 'none'}"))
    with pytest.raises(DataError, match="no mined.json"):
        Trainer(make_config(tmp_path, f"real_pairs.root={kitti_world}"))
    with pytest.raises(DataError, match="no mined Pedestrian tracklet"):
        Trainer(make_config(tmp_path, *real_overrides(mined_tree), "data.category=Pedestrian"))


def test_objects_seen_too_short_are_not_trained_on(make_config, tmp_path_factory):
    """``real_pairs.min_observed_length`` leaves out training objects whose ends mining had to
    guess; the held-out objects stay; none left is an error that says what to lower."""
    from mcstn.training.real_pairs import open_real_pairs

    root = write_line_world(tmp_path_factory.mktemp("seen"), scenes=1, seed=7)
    objects = [{"index": k, "observed_length_width": [2.5 + k, 1.8]} for k in (0, 1)]
    summary = {"track_objects": {"0": 0, "1": 1}, "objects": objects}
    (root / "mined.json").write_text(json.dumps(summary))
    out = tmp_path_factory.mktemp("out")
    every = open_real_pairs(make_config(out, *real_overrides(root)))
    (held,) = every.val
    (trained,) = every.train
    seen = 2.5 + every.track_objects[int(trained.track_id)]
    kept = open_real_pairs(
        make_config(out, *real_overrides(root), f"real_pairs.min_observed_length={seen}")
    )
    assert [t.id for t in kept.train] == [trained.id] and [t.id for t in kept.val] == [held.id]
    too_long = f"real_pairs.min_observed_length={seen + 0.1}"
    with pytest.raises(DataError, match="leaves no mined training object"):
        open_real_pairs(make_config(out, *real_overrides(root), too_long))


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("fraction", 1.5, "real_pairs.fraction"),
        ("val_objects", 1.0, "real_pairs.val_objects"),
        ("box_shift", -0.1, "real_pairs.box_shift"),
        ("box_shift_z", -0.1, "real_pairs.box_shift_z"),
        ("min_observed_length", -1.0, "real_pairs.min_observed_length"),
    ],
)
def test_real_pairs_config_rejects_impossible_values(key, value, match):
    from mcstn.config.schema import RealPairsConfig
    from mcstn.errors import ConfigError

    RealPairsConfig(box_shift=0.3).validate()
    with pytest.raises(ConfigError, match=match):
        RealPairsConfig(**{key: value}).validate()
