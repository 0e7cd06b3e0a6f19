"""Cross-dataset generalisation: a KITTI-trained checkpoint evaluated by ``mcstn eval`` on the
nuScenes and Waymo layouts of the same synthetic world (class mapping printed with the table),
then ``mcstn report`` over the three eval folders."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mcstn.cli.main import main
from mcstn.config import load_experiment, save_config

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """(tmp dir, KITTI base config file, checkpoint, nuScenes root, Waymo root)."""
    from mcstn.simulator import LidarSensor, generate_world
    from mcstn.simulator.layouts import convert_world
    from mcstn.training.trainer import train

    tmp = tmp_path_factory.mktemp("cross")
    world = tmp / "kitti"
    generate_world(
        world, scenes=3, frames=6, seed=2, classes=("Car", "Pedestrian"),
        sensor=LidarSensor(n_azimuth=300),
    )  # fmt: skip
    sets = [
        "model.point_channels=[16, 32]",
        "model.num_heads=4",
        "model.search_points=128",
        "model.template_points=64",
        f"data.root={world}",
        "data.train_split='0'",
        "data.val_split='1'",
        "data.test_split='2'",
        "samples.candidates_per_frame=2",
        "train.batch_size=4",
        "train.epochs=1",
        "train.max_steps_per_epoch=2",
        "train.threads=1",
        "train.val_tracklets=1",
        "train.val_samples=8",
        "train.checkpoint_every_steps=null",
        "train.log_every_s=1000",
        f"train.out_dir={tmp / 'train'}",
    ]
    cfg = load_experiment(REPO / "configs" / "synthetic_car_base.yaml", sets)
    base = tmp / "kitti.yaml"
    save_config(cfg, base)
    train(cfg, log=lambda msg: None)
    nus = convert_world(world, tmp / "nus", format="nuscenes")
    waymo = convert_world(world, tmp / "waymo", format="waymo-sot")
    return tmp, base, tmp / "train" / "last.pt", Path(nus["root"]), Path(waymo["root"])


def test_kitti_checkpoint_on_nuscenes_and_waymo_then_report(setup, capsys):
    tmp, base, ckpt, nus, waymo = setup
    common = ["eval", "--config", str(base), "--checkpoint", str(ckpt), "--quiet"]
    assert main([*common, "--split", "2", "--out", str(tmp / "e_kitti")]) == 0
    kitti_out = capsys.readouterr().out
    assert "class mapping" not in kitti_out  # KITTI on KITTI: no mapping
    split_file = nus / "splits.json"
    nus_sets = ["--set", "data.dataset=nuscenes", "--set", f"data.root={nus}",
                "--set", f"data.split_file={split_file}", "--set", "data.category=car"]  # fmt: skip
    assert main([*common, *nus_sets, "--split", "val", "--out", str(tmp / "e_nus")]) == 0
    nus_out = capsys.readouterr().out
    assert "class mapping: car -> KITTI-trained Car model" in nus_out
    waymo_sets = ["--set", "data.dataset=waymo", "--set", f"data.root={waymo}",
                  "--set", "data.category=vehicle"]  # fmt: skip
    assert main([*common, *waymo_sets, "--split", "all", "--out", str(tmp / "e_waymo")]) == 0
    waymo_out = capsys.readouterr().out
    assert "class mapping: vehicle -> KITTI-trained Car model" in waymo_out
    assert "class mapping: vehicle" in (tmp / "e_waymo" / "table.txt").read_text()

    md = tmp / "report.md"
    dirs = [str(tmp / d) for d in ("e_kitti", "e_nus", "e_waymo")]
    assert main(["report", *dirs, "--out", str(md), "--latex", str(tmp / "r.tex")]) == 0
    text = md.read_text()
    titles = [line for line in text.splitlines() if line.startswith("**")]
    assert [t.split(" — ")[0] for t in titles] == ["**KITTI", "**nuScenes", "**Waymo LiDAR-SOT"]
    kitti_part, nus_part, waymo_part = text.split("\n\n**")
    summary = json.loads((tmp / "e_kitti" / "summary.json").read_text())["summary"]
    car = summary["categories"]["Car"]
    assert (
        f"| Ours | {car['frames']} | {car['success']:.1f} | {car['precision']:.1f} |" in kitti_part
    )
    assert "- class mapping: car -> KITTI-trained Car model" in nus_part
    # the Waymo difficulty lists are found through the eval folder's data.root
    levels = next(line for line in waymo_part.splitlines() if line.startswith("| Frames: Ours |"))
    cells = [c.strip() for c in levels.strip("|").split("|")][1:5]
    assert all(c.isdigit() for c in cells)
    assert sum(int(c) for c in cells[:3]) == int(cells[3])  # Easy + Medium + Hard = Mean
    assert "no difficulty lists" not in waymo_part
    # same numbers as the per-frame per-difficulty table of mcstn.evaluation.tables.waymo
    from mcstn.data.waymo_sot import WaymoSOT
    from mcstn.evaluation.results import EvaluationResult
    from mcstn.evaluation.tables.waymo import difficulty_summary

    result = EvaluationResult.from_json(tmp / "e_waymo" / "result.json")
    exact = difficulty_summary(result, WaymoSOT(waymo, category="vehicle").difficulties())
    for name, key in (("Success", "success"), ("Precision", "precision")):
        line = next(x for x in waymo_part.splitlines() if x.startswith(f"| {name}: Ours |"))
        got = [c.strip() for c in line.strip("|").split("|")][1:5]
        assert got == [
            f"{exact['vehicle'][lv][key]:.1f}" for lv in ("Easy", "Medium", "Hard", "Mean")
        ]
    assert "\\label{table:waymo}" in (tmp / "r.tex").read_text()
