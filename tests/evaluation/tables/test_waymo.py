"""The Waymo LiDAR-SOT tables: per-difficulty numbers of one result, and the paper layout of
``mcstn report`` from an eval folder."""

from __future__ import annotations

import numpy as np

from mcstn.cli.main import main
from mcstn.evaluation.metrics import precision, success
from mcstn.evaluation.results import EvaluationResult, TrackletResult
from mcstn.evaluation.tables.waymo import difficulty_summary, waymo_table


def _result(specs):
    """Tracklets (id, category, frames, centre offset in m) with pred = GT shifted in x."""
    tracks = []
    for tid, cat, n, offset in specs:
        gt = np.tile([0.0, 0.0, 0.0, 2.0, 4.0, 1.5, 0.0], (n, 1))
        pred = gt.copy()
        pred[:, 0] += offset
        tracks.append(TrackletResult.from_boxes(tid, cat, pred, gt))
    return EvaluationResult(tracks)


def test_waymo_table_numbers():
    specs = [
        ("a", "vehicle", 10, 0.0),
        ("b", "vehicle", 30, 1.0),
        ("c", "vehicle", 20, 0.5),
        ("d", "vehicle", 5, 3.0),
        ("p", "pedestrian", 4, 0.2),
        ("q", "pedestrian", 6, 0.0),
    ]
    result = _result(specs)
    diffs = {"a": "easy", "b": "medium", "c": "hard", "d": "easy", "p": "easy", "q": "hard"}
    summary = difficulty_summary(result, diffs)
    veh = summary["vehicle"]
    assert [veh[r]["frames"] for r in ("Easy", "Medium", "Hard", "Mean")] == [15, 30, 20, 65]
    # offsets 0 m (IoU 1), 0.5 m along a 4 m box (IoU 3.5/4.5), 1 m (IoU 3/5), 3 m (IoU 1/7)
    easy_ious = np.r_[np.ones(10), np.full(5, 1 / 7)]
    assert np.isclose(veh["Easy"]["success"], success(easy_ious))
    assert np.isclose(veh["Easy"]["precision"], precision(np.r_[np.zeros(10), np.full(5, 3.0)]))
    assert np.isclose(veh["Medium"]["success"], success(np.full(30, 3 / 5)))
    assert np.isclose(veh["Hard"]["precision"], precision(np.full(20, 0.5)))
    # Mean = frame-weighted mean of the three rows = the pooled class
    for key in ("success", "precision"):
        weighted = sum(veh[r][key] * veh[r]["frames"] for r in ("Easy", "Medium", "Hard")) / 65
        assert np.isclose(veh["Mean"][key], weighted)
    assert np.isclose(veh["Mean"]["success"], result.success("vehicle"))
    assert summary["pedestrian"]["Medium"]["frames"] == 0
    assert summary["pedestrian"]["Medium"]["success"] == 0.0
    text = waymo_table(result, diffs, title="Waymo — test")
    lines = text.splitlines()
    assert lines[0] == "Waymo — test"
    assert "vehicle" in lines[1] and "pedestrian" in lines[1] and "Precision" in lines[2]
    mean = [line for line in lines if line.startswith("Mean")][0].split("|")
    assert mean[1].strip() == "65" and mean[2].strip() == f"{veh['Mean']['success']:.1f}"
    assert mean[4].strip() == "10"
    text = waymo_table(result, {k: v for k, v in diffs.items() if k != "d"})
    assert "1 tracklet(s) without a difficulty" in text


def test_waymo_table_per_difficulty(tmp_path, tracklet, write_result):
    tracks = [
        tracklet("seg-1", "vehicle", 4, 0),  # easy
        tracklet("seg-2", "vehicle", 2, 1),  # medium
        tracklet("seg-3", "vehicle", 0, 2),  # hard
        tracklet("seg-4", "pedestrian", 2, 0),  # easy
    ]
    levels = {"seg-1": "easy", "seg-2": "medium", "seg-3": "hard", "seg-4": "easy"}
    out = write_result(tmp_path / "w", "waymo", tracks, meta={"difficulties": levels}, split="all")
    md = tmp_path / "w.md"
    assert main(["report", str(out), "--out", str(md)]) == 0
    text = md.read_text()
    assert "| Row | Vehicle Easy | Vehicle Medium | Vehicle Hard | Vehicle Mean |" in text
    rows = {line.split(" | ")[0][2:]: line for line in text.splitlines() if line.startswith("| ")}
    assert rows["Frames: MCSTN (paper)"].startswith(
        "| Frames: MCSTN (paper) | 67832 | 61252 | 56647 | 185731 | 85280 | 82253 | 74219 | 241752"
    )
    assert rows["Frames: Ours"].startswith("| Frames: Ours | 4 | 3 | 2 | 9 | 2 | – | – | 2 |")
    # vehicle Mean pools 6 hits + 3 misses: Success 100 * (2/3 + 0.025 / 3), Precision 66.7
    assert rows["Success: Ours"].startswith("| Success: Ours | 100.0 | 67.5 | 2.5 | 67.5 | 100.0 |")
    assert rows["Success: Ours − paper"].startswith(
        "| Success: Ours − paper | +31.4 | +8.2 | -52.6 | +6.1 | +69.7 |"
    )
    assert rows["Precision: Ours"].startswith("| Precision: Ours | 100.0 | 66.7 | 0.0 | 66.7 |")
    assert "- Mean = all frames of the class pooled (frame-weighted)" in text
    assert "- class mapping: vehicle -> KITTI-trained Car model" in text
    # without difficulty lists: Mean only, said in a note
    bare = write_result(tmp_path / "bare", "waymo", tracks[:1], split="all")
    assert main(["report", str(bare), "--out", str(md)]) == 0
    text = md.read_text()
    assert "| Frames: Ours | – | – | – | 4 |" in text and "no difficulty lists found" in text
