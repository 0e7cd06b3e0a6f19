"""``result.json``: an evaluation written as JSON and read back."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mcstn.evaluation.results import MEAN, EvaluationResult


def test_json_written_and_parsed_back(tmp_path, car_and_pedestrian):
    r = car_and_pedestrian(meta={"dataset": "kitti", "split": "test"})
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
