"""``mcstn reproduce`` end to end on a tiny replayed KITTI world (both parities), its plan,
resuming, and the paper-layout table."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from mcstn.cli.main import main
from mcstn.data.kitti import KittiTracking
from mcstn.errors import ConfigError
from mcstn.evaluation.tables import paper_numbers as paper
from mcstn.experiments.reproduce import RELEASE_OVERRIDES, plan_runs, resolve_classes
from mcstn.simulator import LidarSensor, generate_world

KITTI_SHARED = Path(__file__).resolve().parents[3] / "shared" / "data" / "kitti_tracking"
CLASSES = "Pedestrian,Cyclist"  # both in sequences 0 (train), 17 (val) and 19 (test)
TINY = [
    "data.train_split=0-0",  # the tiny world's only training / validation sequences
    "data.val_split=17-17",
    "model.point_channels=[16, 32]",
    "model.num_heads=4",
    "model.search_points=64",
    "model.template_points=32",
    "train.epochs=2",
    "train.batch_size=8",
    "train.max_steps_per_epoch=2",
    "train.val_tracklets=1",
    "train.val_samples=8",
    "train.workers=0",
    "train.checkpoint_every_steps=null",
]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    if not (KITTI_SHARED / "label_02").is_dir():
        pytest.skip("../shared/data/kitti_tracking is not present")
    root = tmp_path_factory.mktemp("replay")
    generate_world(
        root,
        frames=5,
        trajectories=KITTI_SHARED / "label_02",
        sensor=LidarSensor(n_azimuth=96),
        sequences=[0, 17, 19, 20],
    )
    return root


def _reproduce(world, out, *extra):
    sets = [a for s in TINY for a in ("--set", s)]
    args = ["reproduce", "--root", str(world), "--out", str(out), "--classes", CLASSES]
    return main([*args, *sets, *extra])


def test_plan_sets_the_parity_and_the_paper_configs(tmp_path):
    assert resolve_classes("car, VAN") == ["Car", "Van"]
    with pytest.raises(ConfigError):
        resolve_classes("Truck")
    clean = plan_runs("/k", tmp_path, "Car,Van", "clean", config_dir="configs")
    release = plan_runs("/k", tmp_path, "Car,Van", "release", config_dir="configs")
    assert [r.category for r in clean] == ["Car", "Van"]
    c, r = clean[1].config, release[1].config
    assert c.data.category == "Van" and c.data.root == "/k" and c.train.epochs == 40
    assert (c.model.legacy_clamp, c.samples.first_frame_samples, c.train.amp) == (
        False,
        False,
        True,
    )
    assert (c.train.test_checkpoint, c.data.legacy_calibration, c.eval.iou_mode) == (
        "best",
        False,
        "exact",
    )
    assert r.model.legacy_clamp and r.samples.first_frame_samples and not r.train.amp
    assert r.train.test_checkpoint == "last" and r.data.legacy_calibration
    assert r.eval.iou_mode == "legacy" and r.data.nuscenes_view == "front"
    assert len(RELEASE_OVERRIDES) == 7
    assert clean[0].train_dir == tmp_path / "Car" / "train"
    with pytest.raises(ConfigError, match="Van"):
        plan_runs("/k", tmp_path, "Car,Van", checkpoints={"Car": "synthetic-car"})


def test_reproduce_end_to_end_clean_then_resume(world, tmp_path, capsys):
    out = tmp_path / "clean"
    assert _reproduce(world, out, "--seeds", "2") == 0
    printed = capsys.readouterr().out
    assert "MCSTN (paper)" in printed and "56.8 / 83.7" in printed and "±" in printed
    results = json.loads((out / "results.json").read_text())
    test = KittiTracking(world, "test", ["Pedestrian", "Cyclist"])
    frames = {c: sum(len(t) for t in test.tracklets if t.category == c) for c in CLASSES.split(",")}
    rows = results["seeds"]["categories"]
    assert {c: rows[c]["frames"] for c in frames} == frames
    assert rows["Mean"]["frames"] == sum(frames.values()) and results["seeds"]["seeds"] == [0, 1]
    for cat in frames:
        summaries = [
            json.loads((out / cat / "eval_test" / f"seed_{s}" / "summary.json").read_text())
            for s in (0, 1)
        ]
        got = [s["summary"]["categories"][cat]["success"] for s in summaries]
        assert rows[cat]["success"] == pytest.approx(got)
        assert summaries[0]["meta"]["checkpoint"].endswith("best.pt")  # clean: val-selected
    table = (out / "table.md").read_text()
    assert f"Pedestrian ({paper.KITTI_FRAMES['Pedestrian']})" in table
    assert "2 sampling seeds" in table and r"$\pm$" in (out / "table.tex").read_text()
    # re-running continues: nothing is retrained or re-evaluated, the table is the same
    last = out / "Pedestrian" / "train" / "last.pt"
    stamp = last.stat().st_mtime_ns
    assert _reproduce(world, out, "--seeds", "2") == 0
    assert last.stat().st_mtime_ns == stamp and (out / "table.md").read_text() == table
    # one more epoch: training continues from last.pt, the evaluations follow the new model
    assert _reproduce(world, out, "--seeds", "2", "--set", "train.epochs=3") == 0
    metrics = (out / "Pedestrian" / "train" / "metrics.csv").read_text().strip().splitlines()
    assert len(metrics) == 1 + 3


def test_reproduce_release_parity_and_dry_run(world, tmp_path, capsys):
    out = tmp_path / "release"
    extra = ("--parity", "release", "--set", "train.epochs=1", "--baselines", "previous_box")
    assert _reproduce(world, out, *extra) == 0
    assert "| Previous box |" in (out / "table.md").read_text()
    assert (out / "baselines" / "previous_box" / "Cyclist.json").is_file()
    cfg = yaml.safe_load((out / "Cyclist" / "train" / "config.yaml").read_text())
    assert cfg["model"]["legacy_clamp"] and cfg["samples"]["first_frame_samples"]
    assert cfg["data"]["legacy_calibration"] and cfg["train"]["amp"] is False
    summary = json.loads((out / "Cyclist" / "eval_test" / "seed_0" / "summary.json").read_text())
    assert summary["summary"]["iou_mode"] == "legacy"
    assert summary["meta"]["checkpoint"].endswith("last.pt")  # the release's final epoch
    capsys.readouterr()
    assert _reproduce(world, tmp_path / "dry", "--dry-run") == 0
    printed = capsys.readouterr().out
    assert "measured training step (cpu, batch 8)" in printed and "Pedestrian:" in printed
    assert not (tmp_path / "dry" / "Pedestrian" / "train").exists()  # nothing trained


@pytest.fixture(scope="module")
def given_model(tmp_path_factory):
    """A generated world of the test scenes 19-20 and a small random network (4 heads)."""
    import torch

    from mcstn.config import ExperimentConfig, ModelConfig
    from mcstn.model import MCSTN
    from mcstn.model.checkpoints import save_weights

    base = tmp_path_factory.mktemp("given")
    generate_world(
        base / "world", scenes=2, frames=3, first_scene=19, classes=("Car",), seed=3,
        sensor=LidarSensor(n_azimuth=256),
    )  # fmt: skip
    cfg = ExperimentConfig(model=ModelConfig(point_channels=(16, 32), num_heads=4))
    cfg.model.search_points, cfg.model.template_points = 64, 32
    torch.manual_seed(0)
    return base / "world", save_weights(MCSTN(cfg.model), cfg, base / "model.pt")


def test_reproduce_given_model_refuses_fixed_fields_and_records_test_time_ones(
    given_model, tmp_path, capsys
):
    world, ckpt = given_model
    args = ["reproduce", "--root", str(world), "--classes", "Car", "--max-tracklets", "1"]
    args += ["--checkpoint", f"Car={ckpt}"]
    assert main([*args, "--out", str(tmp_path / "a"), "--set", "model.num_heads=8"]) == 1
    assert "model.num_heads: the network has 4, the run asks for 8" in capsys.readouterr().err
    out = tmp_path / "b"
    sets = ["--set", "model.search_points=48", "--set", "tracker.search_margin_xy=1.5"]
    assert main([*args, "--out", str(out), *sets]) == 0
    saved = yaml.safe_load((out / "Car" / "eval_test" / "seed_0" / "config.yaml").read_text())
    assert saved["model"]["search_points"] == 48 and saved["model"]["num_heads"] == 4
    assert saved["model"]["template_points"] == 32  # not set: the network's
    assert saved["tracker"]["search_margin_xy"] == 1.5
