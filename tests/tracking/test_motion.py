"""The motion prior for long gaps between scans and the evidence behind ``lost``
(design §3.4)."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.geometry import apply_offset
from mcstn.model import MCSTN
from mcstn.tracking import Tracker
from mcstn.tracking import network as network_module
from mcstn.tracking.motion import (
    elapsed_frames,
    jump_reference,
    motion_deviation,
    predicted_centre,
    search_reference,
    velocity_per_frame,
)
from mcstn.tracking.state import TrackState

from .runs import configured

BOX = np.array([10.0, 0.0, -0.9, 1.8, 4.2, 1.5, 0.0])


def _state(boxes, timestamps=None) -> TrackState:
    boxes = [np.asarray(b, dtype=np.float64) for b in boxes]
    empty = np.zeros((0, 3), np.float32)
    return TrackState(
        boxes[0],
        empty,
        boxes[-1],
        empty,
        np.random.default_rng(0),
        box_points=0,
        history=boxes,
        timestamps=list(timestamps) if timestamps is not None else [None] * len(boxes),
    )


def _reference(state, timestamp):
    elapsed = elapsed_frames(state, timestamp, 0.1)
    return search_reference(state, elapsed, velocity_per_frame(state, 0.1))


def _deviation(state, box, timestamp):
    elapsed = elapsed_frames(state, timestamp, 0.1)
    return motion_deviation(state, box, elapsed, velocity_per_frame(state, 0.1))


def _moved(dx: float) -> np.ndarray:
    box = BOX.copy()
    box[0] += dx
    return box


def test_search_reference_moves_on_only_over_long_known_gaps():
    state = _state([BOX, _moved(1.2)], [0.0, 0.1])  # 12 m/s
    np.testing.assert_array_equal(_reference(state, None), _moved(1.2))
    np.testing.assert_array_equal(_reference(state, 0.2), _moved(1.2))  # one frame
    np.testing.assert_allclose(_reference(state, 1.1), _moved(1.2 + 12 * 0.9))
    untimed = _state([BOX, _moved(1.2)])
    np.testing.assert_array_equal(_reference(untimed, 1.1), _moved(1.2))


def test_motion_deviation_per_nominal_frame():
    state = _state([BOX, _moved(1.0)])
    assert _deviation(state, _moved(2.0), None) == pytest.approx(0.0)
    assert _deviation(state, _moved(4.0), None) == pytest.approx(2.0)
    timed = _state([BOX, _moved(1.0)], [0.0, 0.1])
    # 5 frames later the prediction is 5 m further on; 1 m off it is 0.2 m per frame
    assert _deviation(timed, _moved(7.0), 0.6) == pytest.approx(0.2)
    assert _deviation(_state([BOX]), _moved(9.0), None) == 0.0


def test_the_deviation_counts_nominal_frames_not_the_previous_gap():
    """Boxes 0.2 s apart (2 frames, 1 m): 0.1 s later the prediction is 0.5 m on."""
    timed = _state([BOX, _moved(1.0)], [0.0, 0.2])
    assert elapsed_frames(timed, 0.3, 0.1) == pytest.approx(1.0)
    np.testing.assert_allclose(velocity_per_frame(timed, 0.1), [0.5, 0, 0, 0])
    assert _deviation(timed, _moved(1.5), 0.3) == pytest.approx(0.0)


def _jump(state, timestamp, alpha=1.0, beta=1.0):
    elapsed = elapsed_frames(state, timestamp, 0.1)
    velocity = velocity_per_frame(state, 0.1)
    return jump_reference(state, elapsed, velocity, 0.1, alpha, beta)


def test_the_jump_reference_is_the_constant_velocity_prediction_at_unit_gains():
    rng = np.random.default_rng(2)
    boxes = [_moved(dx) for dx in np.cumsum(rng.uniform(0.5, 1.5, 12))]
    state = _state(boxes, [0.1 * k for k in range(12)])
    expected = predicted_centre(state.previous_box, velocity_per_frame(state, 0.1), 2.0)
    np.testing.assert_array_equal(_jump(state, 1.3), expected)  # the same arithmetic
    # a filter of any gains: exact on a constant velocity, from its first two boxes on
    steady = _state([_moved(0.8 * k) for k in range(8)])
    np.testing.assert_allclose(_jump(steady, None, 0.3, 0.05), [0.8 * 8 + 10.0, 0.0])
    np.testing.assert_allclose(_jump(_state([BOX, _moved(0.8)]), None, 0.3, 0.05), [11.6, 0.0])
    np.testing.assert_allclose(_jump(_state([BOX]), None, 0.3, 0.05), BOX[:2])


def test_a_filtered_jump_reference_is_not_dragged_along_by_a_drifting_box():
    """A car passing 1 m a frame; then its box slides 0.35 m a frame sideways (a passer took
    the network's peak). Against the last-two-boxes prediction only the first slide is a
    surprise (it carries the slide on); against the filter's, every one is."""
    boxes = [_moved(k) for k in range(11)]
    for k in (11, 12, 13):
        slid = _moved(k)
        slid[1] = 0.35 * (k - 10)
        boxes.append(slid)
    surprises = {"plain": [], "filtered": []}
    for k in (11, 12, 13):
        state = _state(boxes[:k])
        for name, gains in (("plain", (1.0, 1.0)), ("filtered", (0.5, 0.1))):
            expected = _jump(state, None, *gains)
            surprises[name].append(float(np.hypot(*(boxes[k][:2] - expected))))
    np.testing.assert_allclose(surprises["plain"], [0.35, 0.0, 0.0], atol=1e-9)
    assert surprises["filtered"][0] == pytest.approx(0.35)
    assert min(surprises["filtered"][1:]) > 0.45


def test_jump_prediction_gains_must_lie_in_zero_to_one():
    from mcstn.config.tracker import JumpPredictionConfig
    from mcstn.errors import ConfigError

    for bad in ({"alpha": 0.0}, {"beta": 1.5}, {"window": 1}):
        with pytest.raises(ConfigError, match="jump_prediction"):
            JumpPredictionConfig(**bad).validate()


def test_one_scan_without_a_timestamp_is_one_frame_for_every_reader():
    """The last box has no time: the scan after it is one frame later for the motion prior,
    the deviation and the height prior alike (no shift, no stretched prediction)."""
    state = _state([BOX, _moved(1.0), _moved(2.0)], [0.0, 0.1, None])
    assert elapsed_frames(state, 0.4, 0.1) == 1.0
    speed = velocity_per_frame(state, 0.1)[0]
    assert speed == pytest.approx(1.0)  # last two boxes: one frame assumed
    np.testing.assert_array_equal(_reference(state, 0.4), _moved(2.0))
    assert _deviation(state, _moved(3.0), 0.4) == pytest.approx(0.0)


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
    monkeypatch.setattr(network_module, "predict_boxes", _centroid_network)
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
        assert results[1].lost_reason == "no_points"


def test_lost_reflects_a_low_score(tiny_config, monkeypatch):
    monkeypatch.setattr(network_module, "predict_boxes", _centroid_network)  # score 0.8
    for threshold, expected in ((0.5, False), (0.9, True)):
        cfg = configured(tiny_config, f"tracker.lost.min_score={threshold}")
        tracker = Tracker(MCSTN(cfg.model), cfg)
        rng = np.random.default_rng(0)
        tracker.init(_object_scan(BOX, rng), BOX)
        result = tracker.track(_object_scan(BOX, rng))
        assert result.lost is expected and result.no_points is False
        assert result.lost_reason == ("low_score" if expected else "")
