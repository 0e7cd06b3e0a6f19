"""``mcstn track --boxes`` (many objects), ``--method`` (every tracker), recordings as
``--scans``, and the first-box check."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from mcstn.cli.main import main
from mcstn.data.track_files import CSV_FIELDS, ROW_FIELDS

from .track_scenes import (
    CAR,
    PEDESTRIAN,
    box_arg,
    scan_scene,
    write_first_boxes,
)


@pytest.fixture
def scene(tmp_path, rng):
    return scan_scene(tmp_path, rng)


def _track(*argv) -> int:
    return main(["track", *map(str, argv)])


@pytest.mark.parametrize("method", ["mcstn", "registration", "kalman", "previous"])
def test_many_objects_equal_one_object_runs(tmp_path, scene, method):
    folder, _, ckpt = scene
    write_first_boxes(tmp_path / "first.csv", [("7", "Car", CAR), ("12", "pedestrian", PEDESTRIAN)])
    many = tmp_path / "many.json"
    ckpt_args = ["--checkpoint", ckpt] if method == "mcstn" else []
    common = ["--scans", folder, "--method", method, *ckpt_args]
    assert _track(*common, "--boxes", tmp_path / "first.csv", "--out", many) == 0
    data = json.loads(many.read_text())
    assert [(t["track_id"], t["class"]) for t in data["tracks"]] == [
        (7, "Car"),
        (12, "Pedestrian"),
    ]
    for track, box in zip(data["tracks"], (CAR, PEDESTRIAN)):
        one = tmp_path / f"one_{track['track_id']}.json"
        assert _track(*common, f"--box={box_arg(box)}", "--out", one) == 0
        (alone,) = json.loads(one.read_text())["tracks"]
        assert track["frames"] == alone["frames"]  # the same numbers
        assert [f["frame"] for f in track["frames"]] == [0, 1, 2, 3]
    rows = list(csv.DictReader(many.with_suffix(".csv").open()))
    assert list(rows[0])[:6] == ["track_id", "class", "status", "first_box_points", "frame", "file"]
    assert [r["track_id"] for r in rows] == ["7"] * 4 + ["12"] * 4
    assert float(rows[5]["x"]) == data["tracks"][1]["frames"][1]["box"][0]


def test_every_method_writes_the_same_outputs(tmp_path, scene):
    folder, _, _ = scene
    layouts = set()
    for method in ("registration", "kalman", "previous"):
        out = tmp_path / f"{method}.json"
        assert (
            _track("--scans", folder, f"--box={box_arg(CAR)}", "--method", method, "--out", out)
            == 0
        )
        frames = json.loads(out.read_text())["tracks"][0]["frames"]
        layouts.add(tuple(frames[1]))
        lines = out.with_suffix(".csv").read_text().splitlines()
        assert lines[0] == ",".join(CSV_FIELDS) and len(lines) == 5
        if method == "previous":
            assert all(f["box"] == list(CAR) for f in frames)
        else:  # the object moves 0.5 m a frame along x
            assert frames[-1]["box"][0] > CAR[0] + 0.5
    assert layouts == {ROW_FIELDS}


def test_boxes_pick_the_shipped_weights_per_class(tmp_path, scene, capsys):
    from mcstn.cli.track_setup import checkpoint_for, parse_checkpoints

    assert checkpoint_for("Van", {}) == "synthetic-car"
    assert checkpoint_for("Cyclist", {}) == "synthetic-pedestrian"
    mapping = parse_checkpoints("car=synthetic-pedestrian")
    assert checkpoint_for("Car", mapping) == "synthetic-pedestrian"
    assert checkpoint_for("Pedestrian", mapping) == "synthetic-pedestrian"
    folder, _, ckpt = scene
    write_first_boxes(tmp_path / "first.csv", [("1", "Car", CAR), ("2", "Truck", CAR)])
    argv = ["--scans", folder, "--boxes", tmp_path / "first.csv", "--out", tmp_path / "o.json"]
    assert _track(*argv) == 1
    err = capsys.readouterr().err
    assert "no weights for class 'Truck'" in err and "--checkpoint Truck=NAME_OR_FILE" in err
    assert _track(*argv, "--checkpoint", f"Truck={ckpt}") == 0
    tracks = json.loads((tmp_path / "o.json").read_text())["tracks"]
    assert [len(t["frames"]) for t in tracks] == [4, 4]


def test_bad_boxes_csv_names_the_columns(tmp_path, scene, capsys):
    folder, _, _ = scene
    (tmp_path / "first.csv").write_text("id,x,y\n1,2,3\n")
    argv = ["--scans", folder, "--boxes", tmp_path / "first.csv", "--out", tmp_path / "o.json"]
    assert _track(*argv, "--method", "previous") == 1
    assert "columns track_id,class,x,y,z,w,l,h,yaw needed" in capsys.readouterr().err


def test_an_empty_first_box_is_refused_with_what_to_check(tmp_path, scene, capsys):
    folder, _, ckpt = scene
    far = CAR.copy()
    far[:2] = [700.0, 20.0]
    argv = ["--scans", folder, f"--box={box_arg(far)}", "--checkpoint", ckpt]
    assert _track(*argv, "--out", tmp_path / "o.json") == 1
    err = capsys.readouterr().err
    assert "the first box holds 0 scan points (the nearest is 67" in err
    for hint in ("sensor frame", "metres", "x,y,z,w,l,h,yaw", "l,w,h", "--allow-empty-start"):
        assert hint in err
    assert not (tmp_path / "o.json").exists()
    assert _track(*argv, "--out", tmp_path / "o.json", "--allow-empty-start") == 0
    assert len(json.loads((tmp_path / "o.json").read_text())["tracks"][0]["frames"]) == 4


def test_first_box_hints_swapped_sizes_and_degrees(rng):
    from mcstn.cli.track_targets import Target, first_box_problems

    points = CAR[:3] + rng.uniform(-0.49, 0.49, (40, 3)) * [4.0, 0.3, 1.5]  # long and thin
    box = np.array([*CAR[:3], 0.3, 4.0, 1.5, 0.0])
    swapped = box[[0, 1, 2, 4, 3, 5, 6]]
    (line,) = first_box_problems(points, [Target(swapped, 3, "Car")], 5)
    assert (
        line.startswith("track 3 (Car) holds") and "with w and l swapped it would hold 40" in line
    )
    degrees = box.copy()
    degrees[6] = 90.0
    (line,) = first_box_problems(points, [Target(degrees)], 5)
    assert "looks like degrees" in line
    assert first_box_problems(points, [Target(box)], 5) == []


def test_track_reads_a_recording_with_its_times(tmp_path, scene, rng):
    pytest.importorskip("rosbags")
    from tests.data.recording_files import make_cloud, write_bag

    folder, scans, ckpt = scene
    stamps = [(1_700_000_000, 100_000_000 * i) for i in range(len(scans))]
    bag = write_bag(tmp_path / "drive.bag", [make_cloud(s) for s in scans], stamps, topic="/lidar")
    common = [f"--box={box_arg(CAR)}", "--checkpoint", ckpt]
    assert _track("--scans", bag, "--topic", "/lidar", *common, "--out", tmp_path / "bag.json") == 0
    assert _track("--scans", folder, *common, "--out", tmp_path / "folder.json") == 0
    from_bag = json.loads((tmp_path / "bag.json").read_text())["tracks"][0]["frames"]
    from_folder = json.loads((tmp_path / "folder.json").read_text())["tracks"][0]["frames"]
    assert [f["box"] for f in from_bag] == [f["box"] for f in from_folder]
    assert [f["file"] for f in from_bag] == [f"drive.bag#{i}" for i in range(4)]
    np.testing.assert_allclose([f["time"] for f in from_bag], [1.7e9 + 0.1 * i for i in range(4)])
    times = [line.split(",")[6] for line in (tmp_path / "bag.csv").read_text().splitlines()]
    assert times[0] == "time" and float(times[2]) == 1700000000.1
