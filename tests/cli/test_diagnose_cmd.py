import json

import numpy as np
import pytest
import torch
import yaml

from mcstn.cli.main import main
from mcstn.config import ExperimentConfig, ModelConfig, save_config
from mcstn.evaluation.diagnose_errors import SUMMARY_KEYS
from mcstn.model import MCSTN
from mcstn.model.checkpoints import save_weights
from mcstn.simulator import generate_world
from mcstn.tracking.baselines import baseline_trackers


@pytest.fixture(scope="module")
def tiny_world(tmp_path_factory):
    """A one-scene synthetic world, its config and a small random network."""
    base = tmp_path_factory.mktemp("diagnose")
    generate_world(base / "world", scenes=1, frames=4, seed=7, classes=("Car", "Pedestrian"))
    cfg = ExperimentConfig()
    cfg.model = ModelConfig(
        point_channels=(16, 32), num_heads=4, search_points=64, template_points=32
    )
    cfg.data.root = str(base / "world")
    config = base / "config.yaml"
    save_config(cfg, config)
    torch.manual_seed(0)
    ckpt = base / "model.pt"
    save_weights(MCSTN(cfg.model), cfg, ckpt)
    return config, ckpt


def test_diagnose_on_a_tiny_synthetic_world(tiny_world, tmp_path, capsys):
    config, ckpt = tiny_world
    out = tmp_path / "out"
    args = ["diagnose", "--config", str(config), "--checkpoint", str(ckpt), "--split", "all"]
    code = main(
        [*args, "--category", "all", "--frames", "0,3", "--min-points", "5"] + ["--out", str(out)]
    )
    assert code == 0
    report = json.loads((out / "diagnose.json").read_text())
    printed = capsys.readouterr().out
    assert "Zero-motion diagnostic" in printed and "MCSTN" in printed
    assert set(report) == {"meta", "classes", "table"}
    assert report["meta"]["frames"] == [0, 3] and report["meta"]["offsets"] == 2
    assert report["classes"], "the world has labelled objects"
    for part in report["classes"].values():
        assert part["objects"] > 0 and all(frame in (0, 3) for _, frame in part["frames"])
        for setting in ("zero_offset", "displaced"):
            assert set(part[setting]) == {"MCSTN", *baseline_trackers()}
            for summary in part[setting].values():
                assert set(summary) == set(SUMMARY_KEYS)
                assert all(np.isfinite(v) for v in summary.values())
        assert part["zero_offset"]["Previous box"]["iou3d"] == pytest.approx(1.0)
        assert part["zero_offset"]["Previous box"]["centre_error_m"] == 0.0
        assert part["displaced"]["Previous box"]["objects"] == 2 * part["objects"]
        # registration of the template onto its own scan keeps the box (to millimetres)
        assert part["zero_offset"]["Registration (ICP)"]["centre_error_m"] < 0.01


def test_diagnose_baselines_only_and_bad_sigma(tiny_world, tmp_path, capsys):
    config, _ = tiny_world
    out = tmp_path / "base"
    args = ["diagnose", "--config", str(config), "--split", "all", "--out", str(out)]
    assert main([*args, "--category", "Car", "--offsets", "0", "--min-points", "5"]) == 0
    report = json.loads((out / "diagnose.json").read_text())
    car = report["classes"]["Car"]
    assert "MCSTN" not in car["zero_offset"] and car["displaced"]["Previous box"]["objects"] == 0
    assert (out / "cases.csv").read_text().startswith("method,category,tracklet")
    assert main([*args, "--offset-sigma", "1,2"]) == 1
    assert "--offset-sigma" in capsys.readouterr().err


def test_diagnose_refuses_fixed_fields_and_records_test_time_ones(tiny_world, tmp_path, capsys):
    config, ckpt = tiny_world
    out = tmp_path / "out"
    args = ["diagnose", "--config", str(config), "--checkpoint", str(ckpt), "--split", "all"]
    args += ["--category", "Car", "--frames", "0", "--min-points", "5", "--out", str(out)]
    assert main([*args, "--no-baselines", "--set", "model.num_heads=8"]) == 1
    assert "model.num_heads: the network has 4" in capsys.readouterr().err
    sets = ["--set", "model.search_points=48", "--set", "tracker.seed=3"]
    assert main([*args, "--no-baselines", *sets]) == 0
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["model"]["search_points"] == 48 and saved["model"]["num_heads"] == 4
    assert saved["tracker"]["seed"] == 3


def _own_scans_case(tiny_world, tmp_path):
    """(scans folder, first box text, labels CSV) of the tiny world's first Car, as a user
    would hold them: a folder of scans, one box, later boxes in a track CSV."""
    from mcstn.data.kitti import KittiTracking

    world = tiny_world[0].parent / "world"
    car = KittiTracking(world, split="all", category="Car").tracklets[0]
    assert car.frames[0] == 0
    labels = tmp_path / "labels.csv"
    lines = ["frame,x,y,z,w,l,h,yaw"]
    lines += [f"{f}," + ",".join(map(str, b)) for f, b in zip(car.frames, car.boxes)]
    labels.write_text("\n".join(lines) + "\n")
    return world / "velodyne" / "0000", ",".join(map(str, car.boxes[0])), labels, car


def test_diagnose_own_scans_with_a_box_and_labels(tiny_world, tmp_path, capsys):
    _, ckpt = tiny_world
    scans, box, labels, car = _own_scans_case(tiny_world, tmp_path)
    out = tmp_path / "out"
    argv = ["diagnose", "--scans", str(scans), f"--box={box}", "--checkpoint", str(ckpt)]
    argv += ["--min-points", "5", "--out", str(out)]
    assert main([*argv, "--labels", str(labels)]) == 0
    assert f"Zero-motion diagnostic: scans {scans}" in capsys.readouterr().out
    report = json.loads((out / "diagnose.json").read_text())
    assert report["meta"]["dataset"] == "scans" and report["meta"]["root"] == str(scans)
    np.testing.assert_allclose(report["meta"]["box"], car.boxes[0])
    part = report["classes"]["Car"]
    assert 1 < part["objects"] <= len(car.frames)
    assert {frame for _, frame in part["frames"]} <= set(car.frames)
    assert part["zero_offset"]["Previous box"]["iou3d"] == pytest.approx(1.0)
    assert {"MCSTN", "MCSTN + calibration", "Previous box"} <= set(part["next_scan"])
    # next scan, previous box: the error is the object's true motion between the scans
    assert part["next_scan"]["Previous box"]["objects"] >= 1
    # the first box alone: the first scan only, no next-scan step
    assert main(argv) == 0
    part = json.loads((out / "diagnose.json").read_text())["classes"]["Car"]
    assert part["objects"] == 1 and part["frames"] == [["0000", 0]]
    assert set(part["next_scan"]) == {"MCSTN", *baseline_trackers()}  # network raw only
    assert all(row["objects"] == 0 for row in part["next_scan"].values())
    assert part["zero_offset"]["Registration (ICP)"]["centre_error_m"] < 0.01


def test_diagnose_own_scans_mistakes(tiny_world, tmp_path, capsys):
    scans, box, _, _ = _own_scans_case(tiny_world, tmp_path)
    out = ["--out", str(tmp_path / "out")]
    assert main(["diagnose", "--scans", str(scans), *out]) == 1
    assert "--scans needs --box" in capsys.readouterr().err
    assert main(["diagnose", "--box", box, *out]) == 1
    assert "--box and --labels go with --scans" in capsys.readouterr().err
    assert main(["diagnose", *out]) == 1
    assert "--config is needed" in capsys.readouterr().err
    far = "500,500,0,1.8,4.4,1.6,0"  # holds no point: said, not a silent empty table
    assert main(["diagnose", "--scans", str(scans), f"--box={far}", "--no-baselines", *out]) == 1
    capsys.readouterr()
    assert main(["diagnose", "--scans", str(scans), f"--box={far}", *out]) == 0
    assert "the box holds fewer than --min-points 20 scan points (scan 0: 0)" in (
        capsys.readouterr().out
    )
