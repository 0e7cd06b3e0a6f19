"""The outputs of ``mcstn track`` (issue 34 item 5): one JSON layout, a CSV of the same fields,
rounding, ``lost_reason``, a registration score that is its fit, ``--timestamps``; and
``--threads``, frames/s and the progress line (item 3)."""

from __future__ import annotations

import csv
import json
import os

import numpy as np
import pytest
import torch

from mcstn.cli.main import build_parser, main
from mcstn.data.track_files import CSV_FIELDS, ROW_FIELDS

from .track_scenes import CAR, box_arg, scan_scene, write_scan_folder


@pytest.fixture
def scene(tmp_path, rng):
    return scan_scene(tmp_path, rng)


@pytest.fixture(autouse=True)
def _threads(monkeypatch):
    """Each test leaves torch's threads and the thread variables as it found them."""
    before = torch.get_num_threads()
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.delenv(name, raising=False)
    yield
    torch.set_num_threads(before)


def _rows(path) -> list[dict]:
    return json.loads(path.read_text())["tracks"][0]["frames"]


def _run(folder, ckpt, out, *extra) -> list[dict]:
    argv = ["track", "--scans", str(folder), f"--box={box_arg(CAR)}", "--checkpoint", str(ckpt)]
    assert main([*argv, "--out", str(out), *map(str, extra)]) == 0
    return _rows(out)


def _consistent(rows) -> None:
    for row in rows:
        assert row["lost"] == (row["lost_reason"] != ""), row
        assert row["lost_reason"] in ("", "no_points", "low_score", "registration_lost", "jump")


def test_lost_reasons_follow_the_evidence(tmp_path, scene):
    folder, _, ckpt = scene
    only = ["--set", "tracker.network_only=true"]
    rows = _run(folder, ckpt, tmp_path / "low.json", *only, "--set", "tracker.lost.min_score=0.999")
    assert [r["lost_reason"] for r in rows] == ["", "low_score", "low_score", "low_score"]
    _consistent(rows)
    jumps = ["--set", "tracker.lost.max_deviation_m=0.001"]
    rows = _run(folder, ckpt, tmp_path / "jump.json", *only, *jumps)
    assert [r["lost_reason"] for r in rows] == ["", "", "jump", "jump"]  # 2 boxes needed
    rows = _run(folder, ckpt, tmp_path / "default.json")  # every stage of the config
    _consistent(rows)


def test_an_empty_search_region_is_no_points(tmp_path, scene):
    folder, scans, ckpt = scene
    far = scans[2][scans[2][:, 0] > 25]  # nothing near the car in frame 2
    write_scan_folder(folder, [scans[0], scans[1], far, scans[3]])
    rows = _run(folder, ckpt, tmp_path / "o.json", "--set", "tracker.network_only=true")
    assert rows[2]["lost_reason"] == "no_points" and rows[2]["search_points"] < 3
    _consistent(rows)


def test_json_and_csv_hold_the_same_rounded_fields(tmp_path, scene):
    folder, _, ckpt = scene
    out = tmp_path / "o.json"
    data_rows = _run(folder, ckpt, out)
    data = json.loads(out.read_text())
    assert set(data) == {"box_fields", "scans", "method", "skipped_scans", "tracks"}
    (track,) = data["tracks"]
    assert set(track) == {"track_id", "class", "status", "first_box_points", "frames"}
    assert track["track_id"] == 0 and track["first_box_points"] > 100
    lines = list(csv.DictReader(out.with_suffix(".csv").open()))
    assert tuple(lines[0]) == CSV_FIELDS and len(lines) == len(data_rows)
    for row, line in zip(data_rows, lines):
        assert tuple(row) == ROW_FIELDS
        assert all(round(v, 3) == v for v in row["box"]) and round(row["score"], 3) == row["score"]
        assert [float(line[k]) for k in data["box_fields"]] == row["box"]
        assert float(line["score"]) == row["score"] and int(line["frame"]) == row["frame"]
        assert line["lost"] == str(row["lost"]).lower()
        assert line["search_points"] == (
            "" if row["search_points"] is None else str(row["search_points"])
        )
        assert line["track_id"] == "0" and line["status"] == "tracked"
    assert data_rows[0]["search_points"] is None and data_rows[1]["search_points"] > 0


def test_registration_scores_its_fit(tmp_path, scene):
    from mcstn.tracking.registration_tracker import RegistrationTracker

    folder, scans, _ = scene
    out = tmp_path / "reg.json"
    argv = ["track", "--scans", str(folder), f"--box={box_arg(CAR)}", "--method", "registration"]
    assert main([*argv, "--out", str(out)]) == 0
    rows = _rows(out)
    tracker = RegistrationTracker()
    tracker.init(scans[0], CAR, seed=0)
    for row, points in zip(rows[1:], scans[1:]):
        np.testing.assert_allclose(row["box"], tracker.track(points).box, atol=6e-4)
        assert 0.5 < row["score"] <= 1.0  # most of the object's points fit the new scan
    _consistent(rows)


def test_timestamps_of_a_folder_reach_the_motion_prior(tmp_path, scene, capsys):
    from mcstn.tracking import Tracker

    folder, scans, ckpt = scene
    times = [0.0, 0.1, 0.2, 0.6]  # a long gap before the last scan
    (tmp_path / "times.txt").write_text("# seconds\n" + "\n".join(map(str, times)) + "\n")
    only = ["--set", "tracker.network_only=true"]
    rows = _run(folder, ckpt, tmp_path / "t.json", *only, "--timestamps", tmp_path / "times.txt")
    assert [r["time"] for r in rows] == times
    tracker = Tracker.from_checkpoint(ckpt, overrides=["tracker.network_only=true"])
    tracker.init(scans[0], CAR, timestamp=times[0])
    boxes = [tracker.track(s, timestamp=t).box for s, t in zip(scans[1:], times[1:])]
    np.testing.assert_allclose([r["box"] for r in rows[1:]], boxes, atol=6e-4)
    plain = _run(folder, ckpt, tmp_path / "p.json", *only)
    assert plain[3]["box"] != rows[3]["box"] and plain[3]["time"] is None
    named = "\n".join(f"{i:06d}.bin,{t}" for i, t in reversed(list(enumerate(times))))
    (tmp_path / "named.csv").write_text("file,time\n" + named + "\n")
    rows = _run(folder, ckpt, tmp_path / "n.json", *only, "--timestamps", tmp_path / "named.csv")
    assert [r["time"] for r in rows] == times
    argv = ["track", "--scans", str(folder), f"--box={box_arg(CAR)}", "--method", "previous"]
    for text, message in [
        ("0\n0.1\n0.2\n", "3 times for 4 scans"),
        ("0\n0.2\n0.1\n0.3\n", "does not come after"),
        ("0\n100\n200\n300\n", "milliseconds or nanoseconds?"),
    ]:
        (tmp_path / "bad.txt").write_text(text)
        argv_bad = [*argv, "--timestamps", str(tmp_path / "bad.txt")]
        assert main([*argv_bad, "--out", str(tmp_path / "b.json")]) == 1
        assert message in capsys.readouterr().err


def test_threads_on_every_network_command(tmp_path, scene, capsys, monkeypatch):
    folder, _, ckpt = scene
    commands = build_parser()._subparsers._group_actions[0].choices
    network = ["eval", "demo", "diagnose", "train", "reproduce", "ablate", "export", "track"]
    for name in network:
        assert "--threads" in commands[name]._option_string_actions, name
    argv = ["track", "--scans", str(folder), f"--box={box_arg(CAR)}", "--checkpoint", str(ckpt)]
    torch.set_num_threads(2)
    monkeypatch.setattr(os, "getloadavg", lambda: (1.2, 1.0, 1.0))  # one core busy
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    assert main([*argv, "--out", str(tmp_path / "o.json")]) == 0
    assert "1 thread" in capsys.readouterr().out  # the default of track: the free core
    assert torch.get_num_threads() == 2  # and only for the run
    assert main([*argv, "--out", str(tmp_path / "o.json"), "--threads", "2"]) == 0
    assert "2 threads" in capsys.readouterr().out
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    assert main([*argv, "--out", str(tmp_path / "o.json")]) == 0  # OMP_NUM_THREADS is kept
    assert "2 threads" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main([*argv, "--out", str(tmp_path / "o.json"), "--threads", "0"])
    assert "at least 1 thread" in capsys.readouterr().err


def test_the_default_threads_are_the_free_cores(monkeypatch):
    from mcstn.cli.common import free_cores

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3}, raising=False)
    for load, free in ((0.1, 4), (1.4, 3), (2.6, 1), (9.0, 1)):
        monkeypatch.setattr(os, "getloadavg", lambda load=load: (load, 0.0, 0.0))
        assert free_cores() == free

    def unknown():
        raise OSError("no load average here")

    monkeypatch.setattr(os, "getloadavg", unknown)
    assert free_cores() == 1  # the safe choice where the load is unknown


def test_speed_and_progress_are_shown(tmp_path, scene, capsys, monkeypatch):
    from mcstn.cli import track_run

    folder, _, ckpt = scene
    monkeypatch.setattr(track_run, "LONG_INPUT", 4)
    _run(folder, ckpt, tmp_path / "o.json")
    captured = capsys.readouterr()
    assert "frames/s" in captured.out and "track: 4/4 (100%)" in captured.err
    _run(folder, ckpt, tmp_path / "o.json", "--quiet")
    assert "track:" not in capsys.readouterr().err
