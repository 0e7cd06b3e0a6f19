"""``tracklets.csv`` and ``frames.csv`` of an evaluation."""

from __future__ import annotations

import csv

import pytest


def test_tracklets_csv(tmp_path, car_and_pedestrian):
    r = car_and_pedestrian()
    path = r.write_tracklets_csv(tmp_path / "tracklets.csv")
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert [row["tracklet_id"] for row in rows] == ["car0", "ped0"]
    ped = rows[1]
    assert ped["category"] == "Pedestrian" and int(ped["frames"]) == 11
    assert float(ped["success_exact"]) == pytest.approx(r.tracklets[1].success())
    assert float(ped["precision"]) == pytest.approx(r.tracklets[1].precision())
    assert int(ped["no_points_frames"]) == 1 and ped["scene"] == "19"


def test_frames_csv(tmp_path, car_and_pedestrian):
    r = car_and_pedestrian()
    path = r.write_frames_csv(tmp_path / "frames.csv")
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 42
    ped = [row for row in rows if row["tracklet_id"] == "ped0"]
    t = r.tracklets[1]
    assert [int(row["frame_index"]) for row in ped] == list(range(11))
    assert [float(row["iou_exact"]) for row in ped] == t.iou_exact.tolist()
    assert [float(row["distance"]) for row in ped] == t.distances.tolist()
    assert [int(row["search_points"]) for row in ped] == list(range(11))
    assert [int(row["no_points"]) for row in ped] == [0] * 10 + [1]
    assert (
        float(ped[3]["gt_yaw"]) == t.gt_boxes[3, 6]
        and float(ped[3]["pred_x"]) == t.pred_boxes[3, 0]
    )
