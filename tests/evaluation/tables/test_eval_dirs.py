"""``mcstn eval`` folders read back, and the frame-weighted pooling the tables rely on."""

from __future__ import annotations

import pytest

from mcstn.evaluation.results import EvaluationResult
from mcstn.evaluation.tables.eval_dirs import pooled, read_eval_dir


def test_pooled_is_the_frame_weighted_mean(tracklet):
    # Car: 3 hits + 2 misses -> Success 61.0 (IoU 0 >= 0 counts at t = 0), Precision 60.0
    car = EvaluationResult([tracklet("a", "Car", 2, 1), tracklet("b", "Car", 1, 1)])
    assert car.success("Car") == pytest.approx(61.0)
    assert car.precision("Car") == pytest.approx(60.0)
    both = car.merge(EvaluationResult([tracklet("c", "Pedestrian", 0, 2)]))
    rows = [both.summary()["categories"][c] for c in ("Car", "Pedestrian")]
    # pooled Mean = frame-weighted mean of the class rows (what report relies on)
    assert pooled(rows, "success") == pytest.approx(both.success())
    assert pooled(rows, "precision") == pytest.approx(both.precision())
    assert pooled([], "success") is None


def test_read_eval_dir(tmp_path, tracklet, write_result):
    out = write_result(tmp_path / "e", "kitti", [tracklet("19-1", "Car", 1, 1)])
    src = read_eval_dir(out, "X")
    assert (src.label, src.dataset, src.split, src.iou_mode) == ("X", "kitti", "test", "exact")
    assert list(src.categories) == ["Car"] and src.categories["Car"]["frames"] == 2
    assert src.tracklets()[0]["tracklet_id"] == "19-1"
