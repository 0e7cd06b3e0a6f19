"""Evaluation containers: pooling, summaries, tables, JSON and CSV."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from mcstn.evaluation.metrics import success_precision
from mcstn.evaluation.results import (
    MEAN,
    EvaluationResult,
    FrameRecord,
    TrackletResult,
    format_comparison_table,
    order_categories,
)

CAR = np.array([10.0, 2.0, -0.8, 1.6, 3.9, 1.5, 0.3])
PED = np.array([5.0, -3.0, -0.9, 0.6, 0.8, 1.7, -1.0])


def _tracklet(tid, category, gt_box, n, shift=(0.0, 0.0, 0.0), scene=19, **kw):
    gt = np.tile(gt_box, (n, 1))
    gt[:, 0] += np.arange(n) * 0.5
    pred = gt.copy()
    pred[1:, :3] += np.asarray(shift)  # first frame: prediction = GT
    return TrackletResult.from_boxes(tid, category, pred, gt, scene=scene, track_id=tid, **kw)


def _result(**kw) -> EvaluationResult:
    car = _tracklet("car0", "Car", CAR, 31, shift=(0.0, 0.0, 0.0))  # perfect
    ped = _tracklet(
        "ped0",
        "Pedestrian",
        PED,
        11,
        shift=(3.0, 0.0, 0.0),  # lost from frame 1 on
        search_points=np.arange(11),
        no_points=[False] * 10 + [True],
    )
    return EvaluationResult([car, ped], **kw)


def test_frame_record_from_boxes():
    pred = CAR.copy()
    pred[1] += 0.5
    rec = FrameRecord.from_boxes("t", 3, "Car", pred, CAR, search_points=17, no_points=False)
    assert rec.distance == pytest.approx(0.5)
    assert 0.0 < rec.iou_exact < 1.0 and rec.iou_exact == pytest.approx(rec.iou_legacy)
    assert rec.search_points == 17 and not rec.missing_scan


def test_tracklet_from_boxes_and_records_round_trip():
    t = _tracklet("car0", "Car", CAR, 5, shift=(0.3, 0.0, 0.0), missing_scan=[0, 0, 1, 0, 0])
    assert len(t) == 5 and t.iou_exact[0] == pytest.approx(1.0) and t.distances[0] == 0.0
    np.testing.assert_allclose(t.distances[1:], 0.3)
    assert t.missing_scan.tolist() == [False, False, True, False, False]
    back = TrackletResult.from_records(list(t.records()), scene=t.scene, track_id=t.track_id)
    for name in ("frame_indices", "pred_boxes", "gt_boxes", "iou_exact", "distances"):
        np.testing.assert_array_equal(getattr(back, name), getattr(t, name))
    assert back.summary() == t.summary()
    s, p = success_precision(t.iou_exact, t.distances)
    assert t.success() == s and t.precision() == p
    with pytest.raises(ValueError):
        TrackletResult.from_boxes("x", "Car", np.zeros((3, 7)), np.zeros((2, 7)))


def test_pooling_mean_pools_frames_not_categories():
    r = _result()
    # Car: 31 perfect frames. Pedestrian: first frame perfect, 10 frames IoU 0 at 3 m.
    assert r.success("Car") == pytest.approx(100.0) and r.precision("Car") == pytest.approx(100.0)
    s_ped, p_ped = success_precision([1.0] + [0.0] * 10, [0.0] + [3.0] * 10)
    assert r.success("Pedestrian") == pytest.approx(s_ped)
    assert r.precision("Pedestrian") == pytest.approx(p_ped)
    pooled = success_precision([1.0] * 32 + [0.0] * 10, [0.0] * 32 + [3.0] * 10)
    assert r.success(MEAN) == pytest.approx(pooled[0])
    assert r.precision(MEAN) == pytest.approx(pooled[1])
    assert r.precision(MEAN) == pytest.approx(100 * 32 / 42)
    assert r.success(MEAN) != pytest.approx((r.success("Car") + r.success("Pedestrian")) / 2)
    assert r.num_frames(MEAN) == 42 and r.num_frames("Car") == 31  # first frames counted


def test_summary_and_iou_modes():
    car = _tracklet("car0", "Car", CAR, 10)
    # a prediction with a different height: exact and legacy IoU differ
    gt = np.tile([0.0, 0.0, 0.0, 2.0, 4.0, 2.0, 0.0], (4, 1))
    pred = gt.copy()
    pred[:, 2], pred[:, 5] = -0.75, 0.5  # touches the bottom: legacy span [-0.75, -0.25]
    van = TrackletResult.from_boxes("van0", "Van", pred, gt, scene="0020", track_id=4)
    r = EvaluationResult([van, car])
    legacy = EvaluationResult([van, car], iou_mode="legacy")
    np.testing.assert_allclose(van.iou_exact, 0.25)
    np.testing.assert_allclose(van.iou_legacy, 0.0)
    summary = r.summary()
    assert summary["iou_mode"] == "exact"
    rows = summary["categories"]
    assert list(rows) == ["Car", "Van", MEAN]  # display order, Mean last
    assert rows["Van"]["frames"] == 4 and rows["Van"]["tracklets"] == 1
    assert rows[MEAN]["frames"] == 14 and rows[MEAN]["tracklets"] == 2
    assert rows["Van"]["success"] == rows["Van"]["success_exact"] > rows["Van"]["success_legacy"]
    assert legacy.summary()["categories"]["Van"]["success"] == rows["Van"]["success_legacy"]
    assert legacy.success("Van") == pytest.approx(2.5)
    with pytest.raises(ValueError):
        EvaluationResult(iou_mode="bogus")


def test_table_contains_the_numbers():
    r = _result(notes=["class mapping: car -> Car"])
    text = r.table(title="KITTI test", method_name="MCSTN")
    assert "KITTI test" in text and "MCSTN" in text and "class mapping" in text
    for cat in ("Car", "Pedestrian", MEAN):
        line = next(ln for ln in text.splitlines() if ln.startswith(cat))
        cells = [c.strip() for c in line.split("|")]
        assert cells == [
            cat,
            str(r.num_frames(cat)),
            f"{r.success(cat):.1f}",
            f"{r.precision(cat):.1f}",
        ]
    assert text.splitlines()[1].split("|")[0].strip() == "Category"


def test_json_written_and_parsed_back(tmp_path):
    r = _result(meta={"dataset": "kitti", "split": "test"})
    path = r.to_json(tmp_path / "out" / "result.json")
    data = json.loads(path.read_text())
    assert data["iou_mode"] == "exact" and data["meta"]["split"] == "test"
    assert data["summary"][MEAN]["frames"] == 42
    assert data["summary"]["Car"]["success"] == pytest.approx(r.success("Car"))
    assert len(data["tracklet_summaries"]) == 2
    back = EvaluationResult.from_json(path)
    assert back.summary() == r.summary()
    np.testing.assert_array_equal(back.tracklets[1].no_points, r.tracklets[1].no_points)
    light = r.to_json(tmp_path / "light.json", include_frames=False)
    assert "tracklets" not in json.loads(light.read_text())
    with pytest.raises(ValueError):
        EvaluationResult.from_json(light)


def test_tracklets_csv(tmp_path):
    r = _result()
    path = r.write_tracklets_csv(tmp_path / "tracklets.csv")
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert [row["tracklet_id"] for row in rows] == ["car0", "ped0"]
    ped = rows[1]
    assert ped["category"] == "Pedestrian" and int(ped["frames"]) == 11
    assert float(ped["success_exact"]) == pytest.approx(r.tracklets[1].success())
    assert float(ped["precision"]) == pytest.approx(r.tracklets[1].precision())
    assert int(ped["no_points_frames"]) == 1 and ped["scene"] == "19"


def test_frames_csv(tmp_path):
    r = _result()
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


def test_merge():
    r = _result()
    cyc = EvaluationResult([_tracklet("cyc0", "Cyclist", PED, 6, shift=(0.2, 0, 0))], notes=["n"])
    merged = r.merge(cyc)
    assert merged.num_frames(MEAN) == 48 and merged.categories == ["Car", "Pedestrian", "Cyclist"]
    assert merged.notes == ["n"] and r.num_frames(MEAN) == 42  # inputs untouched
    whole = EvaluationResult(r.tracklets + cyc.tracklets)
    assert merged.summary() == whole.summary()
    assert EvaluationResult.merged([r, cyc]).summary() == whole.summary()
    with pytest.raises(ValueError):
        r.merge(r)


def test_comparison_table():
    a = _result()
    b = EvaluationResult([_tracklet("car0", "Car", CAR, 31, shift=(0.4, 0.1, 0.0))])
    text = format_comparison_table({"MCSTN": a, "V2B": b}, title="KITTI")
    lines = text.splitlines()
    assert lines[0] == "KITTI"
    assert "Car (31)" in lines[1] and "Pedestrian (11)*" in lines[1] and "Mean (42)*" in lines[1]
    mcstn = next(ln for ln in lines if ln.startswith("MCSTN"))
    v2b = next(ln for ln in lines if ln.startswith("V2B"))
    assert f"{a.success('Car'):.1f} / {a.precision('Car'):.1f}" in mcstn
    assert f"{a.success(MEAN):.1f} / {a.precision(MEAN):.1f}" in mcstn
    assert f"{b.success('Car'):.1f} / {b.precision('Car'):.1f}" in v2b
    assert "frame counts differ" in text
    same = format_comparison_table({"A": a, "B": a}, categories=["Car"])
    assert "*" not in same and "Pedestrian" not in same and "Mean (42)" in same
    with pytest.raises(ValueError):
        format_comparison_table({})


def test_order_categories():
    assert order_categories(["Cyclist", "zebra", "Car", "Van", "Pedestrian", "alpaca"]) == [
        "Car",
        "Pedestrian",
        "Van",
        "Cyclist",
        "alpaca",
        "zebra",
    ]
