import json

import numpy as np

from mcstn.cli.main import main
from mcstn.model.checkpoints import pretrained_models
from mcstn.tracking import Tracker


def test_shipped_models_load_by_name():
    models = pretrained_models()
    assert {"synthetic-car", "synthetic-pedestrian"} <= set(models)
    for name, entry in models.items():
        tracker = Tracker.from_pretrained(name)
        assert tracker.config.data.category == entry["category"]
        rng = np.random.default_rng(0)
        points = rng.uniform(-20, 20, (5000, 4)).astype(np.float32)
        tracker.init(points, np.array([10.0, 0, -0.9, 1.6, 3.9, 1.5, 0.0]))
        assert np.isfinite(tracker.track(points).box).all()


def test_demo_runs_end_to_end_on_a_tiny_world(tmp_path, capsys):
    out = tmp_path / "demo"
    code = main(["demo", "--out", str(out), "--scenes", "1", "--frames", "25", "--seed", "5"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "MCSTN" in printed and "Kalman" in printed and "Previous box" in printed
    assert "Registration (ICP)" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["methods"]) == {
        "MCSTN",
        "Kalman (CV)",
        "Previous box",
        "Registration (ICP)",
    }
    frames = {m: s["categories"]["Mean"]["frames"] for m, s in summary["methods"].items()}
    assert len(set(frames.values())) == 1 and frames["MCSTN"] > 0  # same frames for all
    assert (out / "curves.png").is_file() and (out / "tracklet.gif").is_file()
    # what the clock measures is in timing.json, never in the summary that must repeat
    assert "fps" not in summary and summary["neighbour_search"] in ("small_gicp", "brute")
    timing = json.loads((out / "timing.json").read_text())
    assert set(timing["fps"]) == set(summary["methods"]) and timing["seconds"] > 0
    # a second demo into the same folder starts from a fresh world (no stale scenes)
    assert main(["demo", "--out", str(out), "--scenes", "1", "--frames", "12", "--no-gif"]) == 0
    again = json.loads((out / "summary.json").read_text())["methods"]["MCSTN"]
    assert 0 < again["categories"]["Mean"]["frames"] < frames["MCSTN"]


def test_two_demo_runs_write_the_same_summary(tmp_path, monkeypatch):
    """The demo's path (track_world, then demo_summary) twice on one tiny world: the same
    summary.json text, byte for byte (timings live in timing.json)."""
    from mcstn.cli.demo_cmd import DEMO_MODELS, demo_summary, track_world
    from mcstn.evaluation.tables.comparison import format_comparison_table
    from mcstn.simulator import LidarSensor, generate_world

    world = tmp_path / "world"
    sensor = LidarSensor(n_azimuth=600)
    generate_world(world, scenes=1, frames=12, seed=7, classes=tuple(DEMO_MODELS), sensor=sensor)
    texts = []
    for _ in range(2):
        results, fps, _ = track_world(world, "cpu")
        table = format_comparison_table(results, title="Synthetic world (seed 7)")
        texts.append(json.dumps(demo_summary(7, "cpu", results, table), indent=2))
        assert all(value > 0 for value in fps.values())
    assert texts[0] == texts[1]
    summary = json.loads(texts[0])
    assert summary["methods"]["MCSTN"]["categories"]["Mean"]["frames"] > 0
    # the ICP's neighbour search changes results, so the summary names it
    from mcstn.tracking import registration

    monkeypatch.setattr(registration, "NEIGHBOUR_SEARCH", "brute")
    assert demo_summary(7, "cpu", results, table)["neighbour_search"] == "brute"


def test_model_weights_says_what_its_success_was_measured_on(capsys):
    from mcstn.model.checkpoints import config_from_checkpoint, load_checkpoint, resolve_source

    assert main(["model", "weights"]) == 0
    out = capsys.readouterr().out
    assert "measured on the checkpoint's validation split" in out
    for name, entry in pretrained_models().items():
        path = resolve_source(name)
        cfg = config_from_checkpoint(load_checkpoint(path), str(path))
        line = next(x for x in out.splitlines() if x.strip().startswith(f"{name}:"))
        assert f"scenes {cfg.data.val_split} of {cfg.data.root}" in line
        assert f"up to {cfg.train.val_tracklets} {entry['category']} tracklets" in line
    assert "not a KITTI or real-LiDAR result" in out
