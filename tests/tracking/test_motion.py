"""The motion prior for long gaps between scans and the evidence behind ``lost``
(design §3.4)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mcstn.geometry import apply_offset
from mcstn.model import MCSTN
from mcstn.tracking import Tracker
from mcstn.tracking import tracker as tracker_module
from mcstn.tracking.state import TrackState, motion_deviation, search_reference

BOX = np.array([10.0, 0.0, -0.9, 1.8, 4.2, 1.5, 0.0])


def _state(boxes, timestamps=()) -> TrackState:
    boxes = [np.asarray(b, dtype=np.float64) for b in boxes]
    empty = np.zeros((0, 3), np.float32)
    return TrackState(
        boxes[0],
        empty,
        boxes[-1],
        empty,
        np.random.default_rng(0),
        history=boxes,
        timestamps=list(timestamps),
    )


def _moved(dx: float) -> np.ndarray:
    box = BOX.copy()
    box[0] += dx
    return box


def test_search_reference_moves_on_only_over_long_known_gaps():
    state = _state([BOX, _moved(1.2)], [0.0, 0.1])  # 12 m/s
    np.testing.assert_array_equal(search_reference(state, None), _moved(1.2))
    np.testing.assert_array_equal(search_reference(state, 0.2), _moved(1.2))  # one frame
    np.testing.assert_allclose(search_reference(state, 1.1), _moved(1.2 + 12 * 0.9))
    untimed = _state([BOX, _moved(1.2)])
    np.testing.assert_array_equal(search_reference(untimed, 1.1), _moved(1.2))


def test_motion_deviation_per_nominal_frame():
    state = _state([BOX, _moved(1.0)])
    assert motion_deviation(state, _moved(2.0), None, 0.1) == pytest.approx(0.0)
    assert motion_deviation(state, _moved(4.0), None, 0.1) == pytest.approx(2.0)
    timed = _state([BOX, _moved(1.0)], [0.0, 0.1])
    # 5 frames later the prediction is 5 m further on; 1 m off it is 0.2 m per frame
    assert motion_deviation(timed, _moved(7.0), 0.6, 0.1) == pytest.approx(0.2)
    assert motion_deviation(_state([BOX]), _moved(9.0), None, 0.1) == 0.0


def _object_scan(box, rng) -> np.ndarray:
    local = rng.uniform(-0.5, 0.5, size=(400, 3)) * box[[4, 3, 5]]
    return (local + box[:3]).astype(np.float32)


def _centroid_network(
    model, model_cfg, inputs, device, precision="fp32", generator=None, heads=None
):
    """A stand-in network: the box moves to the centroid of its search points."""
    offsets = np.array([[*s.search.mean(axis=0), 0.0] for s in inputs])
    boxes = apply_offset(np.stack([s.reference_box for s in inputs]), offsets)
    return boxes, np.full(len(inputs), 0.8, dtype=np.float32)


@pytest.mark.parametrize("timed", [False, True])
def test_prior_follows_an_object_across_one_second_gaps(tiny_config, monkeypatch, timed):
    monkeypatch.setattr(tracker_module, "predict_boxes", _centroid_network)
    tracker = Tracker(MCSTN(tiny_config.model), tiny_config)
    rng = np.random.default_rng(0)
    times = [0.0, 0.1, 1.1, 2.1, 3.1]  # two scans at 10 Hz, then one a second
    truth = [_moved(12.0 * t) for t in times]  # 12 m/s along x
    stamp = (lambda t: t) if timed else (lambda t: None)
    tracker.init(_object_scan(truth[0], rng), truth[0], timestamp=stamp(times[0]))
    results = [tracker.track(_object_scan(b, rng), stamp(t)) for b, t in zip(truth[1:], times[1:])]
    errors = [np.hypot(*(r.box[:2] - b[:2])) for r, b in zip(results, truth[1:])]
    if timed:
        assert max(errors) < 0.5 and not any(r.lost for r in results)
    else:  # 12 m beyond the search region: nothing there
        assert results[1].no_points and results[1].lost and errors[-1] > 20


def test_lost_reflects_a_low_score(tiny_config, monkeypatch):
    monkeypatch.setattr(tracker_module, "predict_boxes", _centroid_network)  # score 0.8
    for threshold, expected in ((0.5, False), (0.9, True)):
        cfg = dataclasses.replace(
            tiny_config, tracker=dataclasses.replace(tiny_config.tracker, lost_score=threshold)
        )
        tracker = Tracker(MCSTN(cfg.model), cfg)
        rng = np.random.default_rng(0)
        tracker.init(_object_scan(BOX, rng), BOX)
        result = tracker.track(_object_scan(BOX, rng))
        assert result.lost is expected and result.no_points is False
