"""One evaluated frame as a record."""

from __future__ import annotations

import pytest

from mcstn.evaluation.frame_records import FrameRecord


def test_frame_record_from_boxes(boxes):
    pred = boxes["Car"].copy()
    pred[1] += 0.5
    rec = FrameRecord.from_boxes(
        "t", 3, "Car", pred, boxes["Car"], search_points=17, no_points=False
    )
    assert rec.distance == pytest.approx(0.5)
    assert 0.0 < rec.iou_exact < 1.0 and rec.iou_exact == pytest.approx(rec.iou_legacy)
    assert rec.search_points == 17 and not rec.missing_scan
