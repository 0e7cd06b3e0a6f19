"""Small evaluation results with known numbers, shared by the evaluation tests."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.evaluation.results import EvaluationResult, TrackletResult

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


@pytest.fixture
def boxes() -> dict[str, np.ndarray]:
    """A Car and a Pedestrian GT box (7,), sensor frame."""
    return {"Car": CAR.copy(), "Pedestrian": PED.copy()}


@pytest.fixture
def make_tracklet():
    """``make_tracklet(tid, category, gt_box, n, shift=(dx, dy, dz), scene=19, **kw)``: GT
    moving 0.5 m a frame in x, the prediction = GT shifted by ``shift`` (m) from frame 1 on."""
    return _tracklet


@pytest.fixture
def car_and_pedestrian():
    """``car_and_pedestrian(**kw)``: Car 31 exact frames; Pedestrian 11 frames, 3 m off from
    frame 1 on (search points 0..10, no points in the last frame)."""
    return _result
