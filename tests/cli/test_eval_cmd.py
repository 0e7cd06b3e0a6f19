import json

import numpy as np
import pytest
import torch
import yaml

from mcstn.cli.main import main
from mcstn.config import ExperimentConfig, ModelConfig, save_config
from mcstn.data.calibration import KittiCalibration
from mcstn.data.kitti import KittiTracking
from mcstn.data.labels import label_from_box, read_labels, write_labels
from mcstn.data.scans import write_bin
from mcstn.model import MCSTN
from mcstn.model.checkpoints import save_weights


def _write_tree(root, rng, scenes=(19, 20), frames=6):
    """A small KITTI tracking tree: two moving cars and a pedestrian per scene."""
    calib = KittiCalibration.default()
    for scene in scenes:
        calib.write(root / "calib" / f"{scene:04d}.txt")
        objects = [
            (0, "Car", np.array([8.0, 1.0, -0.9, 1.6, 3.9, 1.5, 0.1]), np.array([0.4, 0.05, 0])),
            (1, "Car", np.array([15.0, -3.0, -0.9, 1.7, 4.2, 1.5, -0.2]), np.array([-0.3, 0, 0])),
            (
                2,
                "Pedestrian",
                np.array([6.0, 4.0, -0.85, 0.6, 0.8, 1.75, 1.5]),
                np.array([0, 0.1, 0]),
            ),
        ]
        labels = []
        for frame in range(frames):
            points = [
                np.column_stack(
                    [rng.uniform(0, 30, 3000), rng.uniform(-12, 12, 3000), np.full(3000, -1.73)]
                )
            ]
            for track_id, category, box, velocity in objects:
                current = box.copy()
                current[:3] += frame * velocity
                labels.append(label_from_box(current, calib, frame, track_id, category))
                local = rng.uniform(-0.5, 0.5, (300, 3)) * current[[4, 3, 5]]
                c, s = np.cos(current[6]), np.sin(current[6])
                points.append(
                    np.column_stack(
                        [
                            c * local[:, 0] - s * local[:, 1] + current[0],
                            s * local[:, 0] + c * local[:, 1] + current[1],
                            local[:, 2] + current[2],
                        ]
                    )
                )
            xyz = np.concatenate(points)
            scan = np.column_stack([xyz, np.zeros(len(xyz))]).astype(np.float32)
            write_bin(root / "velodyne" / f"{scene:04d}" / f"{frame:06d}.bin", scan)
        write_labels(root / "label_02" / f"{scene:04d}.txt", labels)
    return root


@pytest.fixture
def tiny_setup(tmp_path, rng):
    root = _write_tree(tmp_path / "kitti", rng)
    cfg = ExperimentConfig()
    cfg.model = ModelConfig(
        point_channels=(16, 32), num_heads=4, search_points=64, template_points=32
    )
    cfg.data.root = str(root)
    config_path = tmp_path / "config.yaml"
    save_config(cfg, config_path)
    torch.manual_seed(0)
    ckpt = tmp_path / "model.pt"
    save_weights(MCSTN(cfg.model), cfg, ckpt)
    return root, config_path, ckpt


def _eval_car(config_path, ckpt, out, *extra):
    """``mcstn eval`` of the Car tracklets of the test split; returns the exit code."""
    args = ["eval", "--config", str(config_path), "--checkpoint", str(ckpt), "--out", str(out)]
    return main([*args, "--quiet", "--category", "Car", *extra])


def test_eval_writes_every_output(tiny_setup, tmp_path, capsys):
    root, config_path, ckpt = tiny_setup
    out = tmp_path / "eval"
    code = main(
        [
            "eval",
            "--config",
            str(config_path),
            "--checkpoint",
            str(ckpt),
            "--split",
            "test",
            "--category",
            "all",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "Mean" in printed and "Car" in printed and "Pedestrian" in printed
    summary = json.loads((out / "summary.json").read_text())["summary"]["categories"]
    assert summary["Car"]["frames"] == 2 * 2 * 6 and summary["Pedestrian"]["frames"] == 2 * 6
    assert summary["Mean"]["frames"] == 36
    for name in ("table.txt", "tracklets.csv", "frames.csv", "config.yaml"):
        assert (out / name).is_file()
    assert len((out / "frames.csv").read_text().strip().splitlines()) == 36 + 1
    # the KITTI result files parse back with the KITTI reader, first frame = GT
    dataset = KittiTracking(root, split="test", category="all")
    for scene in (19, 20):
        labels = read_labels(out / "kitti_results" / f"{scene:04d}.txt")
        assert len(labels) == 18 and all(lb.score is not None for lb in labels)
        calib = dataset.calibrations[scene]
        first = [lb for lb in labels if lb.frame == 0 and lb.track_id == 0][0]
        gt = next(t for t in dataset.tracklets if t.scene == scene and t.track_id == 0)
        np.testing.assert_allclose(first.to_box(calib), gt.boxes[0], atol=1e-6)


def test_eval_same_seed_is_deterministic(tiny_setup, tmp_path):
    root, config_path, ckpt = tiny_setup
    outputs = []
    for name in ("a", "b"):
        out = tmp_path / name
        _eval_car(config_path, ckpt, out)
        outputs.append((out / "frames.csv").read_text())
    assert outputs[0] == outputs[1]


def test_viz_renders_tracklet_gif_and_curves(tiny_setup, tmp_path):
    from PIL import Image

    root, config_path, ckpt = tiny_setup
    out = tmp_path / "eval"
    _eval_car(config_path, ckpt, out)
    viz = tmp_path / "viz"
    code = main(
        [
            "viz",
            "tracklet",
            "--config",
            str(config_path),
            "--eval-dir",
            str(out),
            "--tracklet",
            "19-0",
            "--out",
            str(viz),
        ]
    )
    assert code == 0
    gif = Image.open(viz / "19-0.gif")
    assert gif.n_frames == 6
    assert len(list((viz / "19-0").glob("*.png"))) == 6
    code = main(["viz", "curves", f"mcstn={out}", "--out", str(tmp_path / "curves.png")])
    assert code == 0 and Image.open(tmp_path / "curves.png").size[0] > 100


def test_interrupted_eval_writes_finished_tracklets(tiny_setup, tmp_path, monkeypatch, capsys):
    """Ctrl-C (KeyboardInterrupt, what SIGINT raises) mid-evaluation: the finished tracklets
    are written, the files say the run was interrupted, the exit code is 130."""
    root, config_path, ckpt = tiny_setup
    calls = {"n": 0}
    original = KittiTracking.load_points

    def interrupting(self, tracklet, index):
        calls["n"] += 1
        if calls["n"] == 16:  # after the first batch of tracklets is under way
            raise KeyboardInterrupt
        return original(self, tracklet, index)

    monkeypatch.setattr(KittiTracking, "load_points", interrupting)
    out = tmp_path / "eval"
    code = _eval_car(config_path, ckpt, out, "--set", "eval.batch_size=1")
    assert code == 130
    assert "interrupted" in capsys.readouterr().out
    data = json.loads((out / "summary.json").read_text())
    assert data["meta"]["interrupted"] is True
    assert any("INTERRUPTED" in note for note in data["notes"])
    frames = data["summary"]["categories"]["Car"]["frames"]
    assert 0 < frames < 24 and frames % 6 == 0  # whole tracklets only


def test_eval_baselines_compare_every_method_on_the_same_tracklets(tiny_setup, tmp_path, capsys):
    root, config_path, ckpt = tiny_setup
    out = tmp_path / "eval"
    code = _eval_car(config_path, ckpt, out, "--baselines", "--max-tracklets", "3")
    assert code == 0
    printed = capsys.readouterr().out
    names = ("MCSTN", "Previous box", "Kalman (CV)", "Registration (ICP)")
    data = json.loads((out / "summary.json").read_text())
    assert list(data["methods"]) == list(names)
    frames = {n: data["methods"][n]["categories"]["Car"]["frames"] for n in names}
    assert set(frames.values()) == {3 * 6}  # the same 3 tracklets for every method
    table = (out / "table.txt").read_text()
    for name in names:
        assert name in printed and name in table and name in data["comparison"]
    for slug in ("previous_box", "kalman_cv", "registration_icp"):
        folder = out / "baselines" / slug
        for name in ("summary.json", "table.txt", "tracklets.csv", "frames.csv", "result.json"):
            assert (folder / name).is_file()
        assert len((folder / "frames.csv").read_text().strip().splitlines()) == 18 + 1
    # the scene's cars move in straight lines on clean box points: registration follows them
    icp = data["methods"]["Registration (ICP)"]["categories"]["Car"]
    still = data["methods"]["Previous box"]["categories"]["Car"]
    assert icp["success"] > still["success"]


def test_eval_with_seeds_reports_mean_and_std(tiny_setup, tmp_path, capsys):
    root, config_path, ckpt = tiny_setup
    out = tmp_path / "seeds"
    assert _eval_car(config_path, ckpt, out, "--seeds", "3") == 0
    printed = capsys.readouterr().out
    assert "±" in printed and "3 sampling seeds (0–2)" in printed
    stats = json.loads((out / "seeds.json").read_text())
    assert stats["seeds"] == [0, 1, 2]
    per_seed = [
        json.loads((out / f"seed_{s}" / "summary.json").read_text())["summary"]["categories"]
        for s in (0, 1, 2)
    ]
    for cat in ("Car", "Mean"):
        row = stats["categories"][cat]
        successes = [p[cat]["success"] for p in per_seed]
        assert row["success"] == pytest.approx(successes)
        assert row["success_mean"] == pytest.approx(np.mean(successes))
        assert row["success_std"] == pytest.approx(np.std(successes, ddof=1))
        assert row["frames"] == 2 * 2 * 6
    # seed s is the plain evaluation with tracker.seed = s; the draws differ between seeds
    plain = tmp_path / "plain1"
    _eval_car(config_path, ckpt, plain, "--set", "tracker.seed=1")
    assert (plain / "frames.csv").read_text() == (out / "seed_1" / "frames.csv").read_text()
    frames = [(out / f"seed_{s}" / "frames.csv").read_text() for s in (0, 1, 2)]
    assert frames[0] != frames[1] != frames[2]
    assert _eval_car(config_path, ckpt, tmp_path / "none", "--seeds", "0") == 1


def test_eval_legacy_clamp_reaches_the_decoder(tiny_setup, tmp_path):
    root, config_path, ckpt = tiny_setup  # the checkpoint was saved with legacy_clamp off
    plain, clamped = tmp_path / "plain", tmp_path / "clamped"
    assert _eval_car(config_path, ckpt, plain) == 0
    assert _eval_car(config_path, ckpt, clamped, "--set", "model.legacy_clamp=true") == 0
    assert (plain / "frames.csv").read_text() != (clamped / "frames.csv").read_text()
    saved = json.loads((clamped / "summary.json").read_text())
    assert saved["summary"]["categories"]["Car"]["frames"] == 2 * 2 * 6
    assert yaml.safe_load((clamped / "config.yaml").read_text())["model"]["legacy_clamp"]


def test_eval_refuses_a_field_the_network_fixes(tiny_setup, tmp_path, capsys):
    root, config_path, ckpt = tiny_setup  # the network has 4 heads
    assert _eval_car(config_path, ckpt, tmp_path / "e", "--set", "model.num_heads=8") == 1
    err = capsys.readouterr().err
    assert "model.num_heads: the network has 4, the run asks for 8" in err
    assert not (tmp_path / "e").exists()  # refused before evaluating


def test_eval_applies_and_records_test_time_fields(tiny_setup, tmp_path):
    root, config_path, ckpt = tiny_setup  # the network samples 64 / 32 points
    out = tmp_path / "e"
    sets = ["model.search_points=48", "model.template_points=24", "tracker.search_margin_xy=1.5"]
    assert _eval_car(config_path, ckpt, out, *[a for s in sets for a in ("--set", s)]) == 0
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert (saved["model"]["search_points"], saved["model"]["template_points"]) == (48, 24)
    assert saved["tracker"]["search_margin_xy"] == 1.5 and saved["model"]["num_heads"] == 4
    plain = tmp_path / "plain"
    assert _eval_car(config_path, ckpt, plain) == 0
    assert (plain / "frames.csv").read_text() != (out / "frames.csv").read_text()
