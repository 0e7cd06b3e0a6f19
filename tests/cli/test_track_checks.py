"""``mcstn track``'s checks before tracking (issue 34 items 2 and 4): boxes that cannot be
meant (an error, ``--force`` goes on), a bottom-centre z (a warning), scans that cannot be
read (an error before any work, or ``--skip-bad-scans``), and ``--boxes`` objects whose first
box is empty (left out and listed)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from mcstn.cli.main import main
from mcstn.cli.track_checks import box_findings, height_offset
from mcstn.cli.track_targets import Target
from mcstn.data.track_files import read_tracks

from .track_scenes import (
    CAR,
    PEDESTRIAN,
    box_arg,
    scan_scene,
    write_first_boxes,
    write_scan_folder,
)


@pytest.fixture
def scene(tmp_path, rng):
    folder, _, checkpoint = scan_scene(tmp_path, rng)
    return folder, checkpoint


def _track(*argv) -> int:
    return main(["track", *map(str, argv)])


def _box(**changes) -> np.ndarray:
    box = CAR.copy()
    for name, value in changes.items():
        box["x,y,z,w,l,h,yaw".split(",").index(name)] = value
    return box


def test_box_numbers_that_cannot_be_meant():
    (wide,) = box_findings(Target(_box(w=4.0, l=1.7), 4, "Car"))
    assert wide.error and "track 4 (Car) is wider than long (w 4 m > l 1.7 m)" in wide.message
    assert "l,w,h order" in wide.message and "10,0,-0.9,1.7,4,1.5,0.1" in wide.message
    assert box_findings(Target(_box(w=4.0, l=1.7), 4, "Cyclist")) == []  # no rule for it
    (long,) = box_findings(Target(np.array([6, 5, -1, 0.6, 1.73, 0.8, 1.2]), 2, "Pedestrian"))
    assert long.error and "is 1.73 m long" in long.message and "h,w,l" in long.message
    (degrees,) = box_findings(Target(_box(yaw=89.4)))
    assert degrees.error and "yaw 89.4, beyond ±2π: degrees?" in degrees.message
    assert "1.560" in degrees.message  # 89.4 degrees in radians
    assert box_findings(Target(CAR, 1, "Car")) == []
    assert box_findings(Target(_box(yaw=-6.2), 1, "Car")) == []


def _parked_car(rng, centre_z: float, h: float = 1.5) -> np.ndarray:
    """A car's surface points (sides and roof) on a road at centre_z - h/2, and the road."""
    ground = centre_z - h / 2
    n = 600
    u = rng.uniform(-0.5, 0.5, (n, 3)) * [4.0, 1.7, h]
    side = rng.integers(0, 3, n)  # 0: long sides, 1: ends, 2: roof
    u[side == 0, 1] = np.sign(u[side == 0, 1]) * 0.85
    u[side == 1, 0] = np.sign(u[side == 1, 0]) * 2.0
    u[side == 2, 2] = h / 2
    car = u + [10.0, 0.0, centre_z]
    road = np.column_stack(
        [rng.uniform(4, 16, 3000), rng.uniform(-5, 5, 3000), np.full(3000, ground)]
    )
    road = road[~((np.abs(road[:, 0] - 10) < 2) & (np.abs(road[:, 1]) < 0.85))]
    return np.concatenate([car, road])


def test_a_bottom_centre_z_is_found_from_the_scan(rng):
    points = _parked_car(rng, centre_z=-0.9)  # the road at -1.65
    right = CAR.copy()
    assert height_offset(points, right) is None
    assert height_offset(points, _box(z=-1.65)) == 1.0  # z is the bottom
    assert height_offset(points, _box(z=-0.15)) == -1.0  # h/2 too high
    assert height_offset(points[:10], _box(z=-1.65)) is None  # too few points to tell


def test_track_warns_of_a_bottom_centre_z_and_refuses_impossible_boxes(tmp_path, rng, capsys):
    folder = tmp_path / "scans"
    write_scan_folder(folder, [_parked_car(rng, -0.9).astype(np.float32) for _ in range(2)])
    out = tmp_path / "o.json"
    common = ["--scans", folder, "--method", "previous", "--out", out]
    assert _track(*common, f"--box={box_arg(_box(z=-1.65))}") == 0
    err = capsys.readouterr().err
    assert "mcstn track: warning: the first box: the road lies at the box's middle" in err
    assert "z + h/2 = -0.900" in err
    assert _track(*common, f"--box={box_arg(CAR)}") == 0
    assert capsys.readouterr().err == ""  # a right box: nothing to say
    wrong = box_arg(_box(w=4.0, l=1.7, yaw=90.0))
    out.unlink()
    assert _track(*common, f"--box={wrong}", "--class", "car") == 1
    err = capsys.readouterr().err
    assert "wider than long" in err and "degrees?" in err and "--force" in err
    assert not out.exists()
    assert _track(*common, f"--box={wrong}", "--class", "Car", "--force") == 0
    err = capsys.readouterr().err
    assert "warning: the first box (Car) is wider than long" in err and "degrees?" in err
    # --method previous without --class: no class, so no size rule (the yaw rule stays)
    assert _track(*common, f"--box={wrong}") == 1
    assert "wider" not in capsys.readouterr().err


def test_a_bad_scan_is_an_error_before_any_work(tmp_path, scene, capsys, monkeypatch):
    folder, ckpt = scene
    last = folder / "000003.bin"
    last.write_bytes(last.read_bytes()[:-6])  # cut short
    from mcstn.cli import track_setup

    def no_tracker(*_):
        raise AssertionError("a tracker was built before the scans were checked")

    monkeypatch.setattr(track_setup.TrackerFactory, "new", no_tracker)
    argv = ["--scans", folder, f"--box={box_arg(CAR)}", "--checkpoint", ckpt]
    assert _track(*argv, "--out", tmp_path / "o.json") == 1
    err = capsys.readouterr().err
    assert "1 of 4 scans cannot be read" in err and "000003.bin: size" in err
    assert "--skip-bad-scans" in err and not (tmp_path / "o.json").exists()
    monkeypatch.undo()
    assert _track(*argv, "--out", tmp_path / "o.json", "--skip-bad-scans") == 0
    captured = capsys.readouterr()
    assert "skipping scan 3" in captured.err and "1 scan skipped" in captured.out
    data = json.loads((tmp_path / "o.json").read_text())
    assert [s["frame"] for s in data["skipped_scans"]] == [3]
    rows = data["tracks"][0]["frames"]
    assert [r["skipped"] for r in rows] == [False, False, False, True]
    assert rows[3]["box"] is None and rows[3]["file"] == "000003.bin"
    assert [r["frame"] for r in read_tracks(tmp_path / "o.json")[0].rows] == [0, 1, 2]
    lines = list(csv.DictReader((tmp_path / "o.csv").open()))
    assert lines[3]["skipped"] == "true" and lines[3]["x"] == ""


def test_a_scan_that_fails_only_when_read_is_skipped_too(tmp_path, scene, capsys):
    folder, _ = scene
    bad = folder / "000002.pcd"
    bad.write_text(
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\n"
        "POINTS 2\nDATA ascii\n1 2 3\nfour five six\n"
    )
    (folder / "000002.bin").unlink()
    argv = ["--scans", folder, f"--box={box_arg(CAR)}", "--method", "kalman"]
    assert _track(*argv, "--out", tmp_path / "o.json") == 1
    assert "000002.pcd" in capsys.readouterr().err
    assert _track(*argv, "--out", tmp_path / "o.json", "--skip-bad-scans") == 0
    rows = json.loads((tmp_path / "o.json").read_text())["tracks"][0]["frames"]
    assert [r["skipped"] for r in rows] == [False, False, True, False]
    assert rows[3]["box"] is not None


def test_the_first_scan_must_be_readable(tmp_path, scene, capsys):
    folder, _ = scene
    (folder / "000000.bin").write_bytes(b"\0" * 5)
    argv = ["--scans", folder, f"--box={box_arg(CAR)}", "--method", "previous"]
    assert _track(*argv, "--skip-bad-scans", "--out", tmp_path / "o.json") == 1
    assert "the first one holds the first boxes" in capsys.readouterr().err


def test_boxes_leave_out_empty_objects_and_list_them(tmp_path, scene, capsys):
    folder, ckpt = scene
    far = _box(x=116.0, y=40.0)
    rows = [("1", "Car", CAR), ("2", "Pedestrian", PEDESTRIAN), ("3", "Car", far)]
    write_first_boxes(tmp_path / "first.csv", rows)
    out = tmp_path / "many.json"
    argv = ["--scans", folder, "--boxes", tmp_path / "first.csv", "--checkpoint", ckpt]
    assert _track(*argv, "--out", out) == 0
    captured = capsys.readouterr()
    assert "warning: track 3 (Car) holds 0 scan points" in captured.err
    assert "left out (at least 5 needed; --allow-empty-start tracks it)" in captured.err
    assert "tracked 2 of 3 objects over 4 frames" in captured.out
    assert "1 left out (too few first-box points: track 3)" in captured.out
    tracks = json.loads(out.read_text())["tracks"]
    assert [(t["track_id"], t["status"]) for t in tracks] == [
        (1, "tracked"),
        (2, "tracked"),
        (3, "too_few_points"),
    ]
    assert tracks[2]["first_box_points"] == 0 and tracks[2]["frames"] == []
    assert tracks[0]["first_box_points"] > 100
    lines = list(csv.DictReader(out.with_suffix(".csv").open()))
    assert len(lines) == 9 and lines[-1]["status"] == "too_few_points" and not lines[-1]["frame"]
    assert [s.track_id for s in read_tracks(out)] == [1, 2]
    assert [s.track_id for s in read_tracks(out.with_suffix(".csv"))] == [1, 2]
    assert _track(*argv, "--out", out, "--allow-empty-start") == 0
    assert [t["status"] for t in json.loads(out.read_text())["tracks"]] == ["tracked"] * 3
    write_first_boxes(tmp_path / "far.csv", [("3", "Car", far), ("4", "Car", _box(x=-80.0))])
    argv = ["--scans", folder, "--boxes", tmp_path / "far.csv", "--checkpoint", ckpt]
    assert _track(*argv, "--out", tmp_path / "far.json") == 1
    err = capsys.readouterr().err
    assert "track 3 (Car) holds 0 scan points" in err and "track 4 (Car) holds 0" in err


def test_boxes_need_whole_number_ids(tmp_path, scene, capsys):
    folder, _ = scene
    write_first_boxes(tmp_path / "first.csv", [("ped-1", "Pedestrian", PEDESTRIAN)])
    argv = ["--scans", folder, "--boxes", tmp_path / "first.csv", "--method", "previous"]
    assert _track(*argv, "--out", tmp_path / "o.json") == 1
    assert "track_id 'ped-1' is not a whole number" in capsys.readouterr().err
