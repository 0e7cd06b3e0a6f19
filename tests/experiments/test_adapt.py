"""``mcstn adapt`` end to end on a tiny simulated parked-rows world (design §4.6): mine, split
by object, fine-tune, validate, write weights that ``mcstn track`` and
``Tracker.from_checkpoint`` load with the starting checkpoint's test-time settings; and the
clear errors (too little to learn from, the starting checkpoint as the output)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from mcstn.cli.main import main
from mcstn.errors import CheckpointError, DataError
from mcstn.experiments.adapt import AdaptSettings, adapt
from mcstn.model.checkpoints import load_checkpoint, load_network, pretrained_path
from mcstn.simulator import LidarSensor, WorldSettings, generate_world
from mcstn.tracking import Tracker

QUICK = ["--epochs", "1", "--steps", "2", "--batch-size", "4", "--threads", "1",
         "--simulated-scenes", "1", "--simulated-frames", "8"]  # fmt: skip


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """25 scans of a parked-rows street and their poses file (the ego's, as mcstn synth
    writes them)."""
    root = tmp_path_factory.mktemp("recording")
    sensor, world = LidarSensor(n_azimuth=600), WorldSettings(parking="rows")
    generate_world(root, frames=25, seed=0, sensor=sensor, settings=world)
    return root


@pytest.fixture(scope="module")
def adapted(recording, tmp_path_factory):
    out = tmp_path_factory.mktemp("adapted") / "my_car.pt"
    scans, poses = recording / "velodyne" / "0000", recording / "poses" / "0000.txt"
    code = main(["adapt", "--scans", str(scans), "--poses", str(poses), "--out", str(out), *QUICK])
    assert code == 0
    return out


def test_adapt_writes_weights_with_the_starting_test_time_settings(adapted, capsys):
    weights = load_checkpoint(adapted)
    meta = weights["meta"]
    assert meta["adapted_from"] == "synthetic-car" and meta["best_epoch"] in (0, 1)
    rows = {(r["weights"], r["tracker"]): r for r in meta["held_out"]}
    assert set(rows) == {
        (w, t) for w in ("start", "adapted") for t in ("defaults", "network alone")
    }
    assert all(0 <= r["success"] <= 100 and 0 <= r["precision"] <= 100 for r in rows.values())
    if meta["best_epoch"] == 0:  # the starting weights handed back, and so their scores
        for t in ("defaults", "network alone"):
            assert rows[("adapted", t)]["success"] == rows[("start", t)]["success"]
    _, shipped = load_network("synthetic-car")
    model, cfg = load_network(adapted)
    assert cfg.tracker == shipped.tracker  # the shipped defaults travel with the weights
    # and so does what the network sees (size normalisation, design §1.1): fine-tuned with it
    assert cfg.model.reference_length == shipped.model.reference_length > 0
    assert cfg.real_pairs.root is not None and cfg.train.validate_start
    assert cfg.real_pairs.fraction == 0.5 and meta["settings"]["simulated_scenes"] == 1
    tracker = Tracker.from_checkpoint(adapted)
    assert tracker.tracker_config == shipped.tracker
    work = adapted.with_name(adapted.name + ".adapt")
    assert (work / "mined" / "mined.json").is_file() and (work / "train" / "metrics.csv").is_file()
    assert len(list((work / "simulated" / "velodyne" / "0000").glob("*.bin"))) == 8
    history = load_checkpoint(work / "train" / "last.pt")["metrics"]["history"]
    assert [row["epoch"] for row in history] == [0, 1]  # the starting weights are epoch 0
    assert "val_success_real" in history[0] and "val_success_sim" not in history[0]


def test_adapted_weights_track(adapted, recording, tmp_path):
    out = tmp_path / "track.json"
    scans = recording / "velodyne" / "0000"
    boxes = _first_box(recording)
    code = main(
        ["track", "--scans", str(scans), "--box", boxes, "--checkpoint", str(adapted),
         "--out", str(out), "--threads", "1"]
    )  # fmt: skip
    assert code == 0
    rows = list(csv.DictReader(out.with_suffix(".csv").open()))
    assert len(rows) == 25


def _first_box(recording: Path) -> str:
    """A car's box in scan 0 (sensor frame), from the world's own labels."""
    from mcstn.data.kitti import KittiTracking

    ds = KittiTracking(recording, split="all", category="Car")
    tracklet = next(t for t in ds.tracklets if t.frames[0] == 0)
    return ",".join(f"{v:.4f}" for v in np.asarray(tracklet.boxes[0]))


def test_refuses_too_little_to_learn_from_and_never_writes_the_start(recording, tmp_path):
    scans, poses = recording / "velodyne" / "0000", recording / "poses" / "0000.txt"
    with pytest.raises(DataError, match="too little to learn from: .* at least 500 wanted"):
        adapt(scans, tmp_path / "a.pt", poses=poses, settings=AdaptSettings(min_objects=500))
    start = tmp_path / "start.pt"
    start.write_bytes(pretrained_path("synthetic-car").read_bytes())
    before = start.read_bytes()
    with pytest.raises(CheckpointError, match="never overwritten"):
        adapt(scans, start, checkpoint=start, poses=poses)
    link = tmp_path / "link.pt"
    link.symlink_to(start)
    with pytest.raises(CheckpointError, match="never overwritten"):
        adapt(scans, link, checkpoint=start, poses=poses)
    assert start.read_bytes() == before
    code = main(["adapt", "--scans", str(scans), "--poses", str(poses), "--out", str(start),
                 "--checkpoint", str(start)])  # fmt: skip
    assert code == 1 and start.read_bytes() == before


def test_flags_set_only_what_the_user_typed():
    from mcstn.cli.adapt_cmd import settings_from_args
    from mcstn.cli.main import build_parser

    def settings(*flags):
        args = build_parser().parse_args(["adapt", "--scans", "s", "--out", "o.pt", *flags])
        return settings_from_args(args)

    assert settings() == AdaptSettings()
    assert settings("--simulated-scenes", "0") == AdaptSettings(simulated_scenes=0, fraction=1.0)
    assert settings("--real-share", "0.5", "--steps", "9").fraction == 0.5
    assert settings("--steps", "9").steps_per_epoch == 9
    with pytest.raises(DataError, match="needs simulated scenes"):
        AdaptSettings(simulated_scenes=0, fraction=0.5).validate()
    with pytest.raises(DataError, match="real share"):
        AdaptSettings(fraction=0.0).validate()
