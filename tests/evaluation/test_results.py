"""Evaluation containers: pooling, summaries, merging, IoU modes."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.evaluation.metrics import success_precision
from mcstn.evaluation.results import MEAN, EvaluationResult, TrackletResult, order_categories


def test_tracklet_from_boxes_and_records_round_trip(make_tracklet, boxes):
    t = make_tracklet(
        "car0", "Car", boxes["Car"], 5, shift=(0.3, 0.0, 0.0), missing_scan=[0, 0, 1, 0, 0]
    )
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


def test_pooling_mean_pools_frames_not_categories(car_and_pedestrian):
    r = car_and_pedestrian()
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


def test_summary_and_iou_modes(make_tracklet, boxes):
    car = make_tracklet("car0", "Car", boxes["Car"], 10)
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


def test_merge(make_tracklet, boxes, car_and_pedestrian):
    r = car_and_pedestrian()
    cyc = EvaluationResult(
        [make_tracklet("cyc0", "Cyclist", boxes["Pedestrian"], 6, shift=(0.2, 0, 0))], notes=["n"]
    )
    merged = r.merge(cyc)
    assert merged.num_frames(MEAN) == 48 and merged.categories == ["Car", "Pedestrian", "Cyclist"]
    assert merged.notes == ["n"] and r.num_frames(MEAN) == 42  # inputs untouched
    whole = EvaluationResult(r.tracklets + cyc.tracklets)
    assert merged.summary() == whole.summary()
    assert EvaluationResult.merged([r, cyc]).summary() == whole.summary()
    with pytest.raises(ValueError):
        r.merge(r)


def test_order_categories():
    assert order_categories(["Cyclist", "zebra", "Car", "Van", "Pedestrian", "alpaca"]) == [
        "Car",
        "Pedestrian",
        "Van",
        "Cyclist",
        "alpaca",
        "zebra",
    ]
