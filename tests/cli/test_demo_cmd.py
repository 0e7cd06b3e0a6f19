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
    # a second demo into the same folder starts from a fresh world (no stale scenes)
    assert main(["demo", "--out", str(out), "--scenes", "1", "--frames", "12", "--no-gif"]) == 0
    again = json.loads((out / "summary.json").read_text())["methods"]["MCSTN"]
    assert 0 < again["categories"]["Mean"]["frames"] < frames["MCSTN"]
