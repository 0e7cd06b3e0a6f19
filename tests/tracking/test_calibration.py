"""First-frame calibration (design §3.3): known answers, the feedback into the state, and the
lockstep evaluator agreeing with the one-object tracker."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mcstn.geometry import apply_offset
from mcstn.model import MCSTN
from mcstn.tracking import Tracker
from mcstn.tracking import network as network_module
from mcstn.tracking.lockstep import track_lockstep, track_sequential
from mcstn.tracking.stages.calibration import Calibration, fit_calibration, start_offsets

from .runs import configured

TRUTH = np.array([10.0, -2.0, -0.9, 1.8, 4.2, 1.5, 0.4])
BIAS = np.array([-0.25, 0.08, 0.12, np.deg2rad(3.0)])  # along, across, up (m), yaw (rad)


def test_fit_recovers_a_constant_error_and_correct_undoes_it():
    predicted = np.repeat(apply_offset(TRUTH, BIAS)[None], 5, axis=0)
    calibration = fit_calibration(predicted, TRUTH)
    np.testing.assert_allclose(calibration.bias, BIAS, atol=1e-12)
    assert calibration.starts == 5
    np.testing.assert_allclose(calibration.correct(predicted), np.tile(TRUTH, (5, 1)), atol=1e-12)
    assert fit_calibration(np.zeros((0, 7)), TRUTH) is None


def test_start_offsets_are_zero_first_then_sampler_draws():
    offsets = start_offsets(TRUTH, 6, (0.32, 0.32, 0.22, 0.71), np.random.default_rng(0))
    assert offsets.shape == (6, 4)
    np.testing.assert_array_equal(offsets[0], 0.0)
    assert (np.abs(offsets[1:, 0]) > 0).all() and (np.abs(offsets[1:, 3]) < np.deg2rad(5)).all()
    again = start_offsets(TRUTH, 6, (0.32, 0.32, 0.22, 0.71), np.random.default_rng(0))
    np.testing.assert_array_equal(offsets, again)


def _biased_oracle(model, model_cfg, inputs, device, precision="fp32", generator=None, heads=None):
    """A network that always finds the (static) object but reports it moved by BIAS."""
    box = apply_offset(TRUTH, BIAS)
    return np.tile(box, (len(inputs), 1)), np.full(len(inputs), 0.9, dtype=np.float32)


def _static_scan(rng) -> np.ndarray:
    local = rng.uniform(-0.5, 0.5, size=(500, 3)) * TRUTH[[4, 3, 5]]
    c, s = np.cos(TRUTH[6]), np.sin(TRUTH[6])
    xy = local[:, :2] @ np.array([[c, s], [-s, c]])
    return np.column_stack([xy + TRUTH[:2], local[:, 2] + TRUTH[2]]).astype(np.float32)


@pytest.mark.parametrize("calibrated", [False, True])
def test_calibration_removes_a_constant_bias_and_feeds_it_back(
    tiny_config, monkeypatch, calibrated
):
    monkeypatch.setattr(network_module, "predict_boxes", _biased_oracle)
    cfg = configured(tiny_config, f"tracker.calibration.enabled={str(calibrated).lower()}")
    tracker = Tracker(MCSTN(cfg.model), cfg)
    rng = np.random.default_rng(0)
    tracker.init(_static_scan(rng), TRUTH)
    boxes = np.stack([tracker.track(_static_scan(rng)).box for _ in range(4)])
    stage = tracker.state.stage("calibration")
    if calibrated:
        assert isinstance(stage.calibration, Calibration)
        np.testing.assert_allclose(stage.calibration.bias, BIAS, atol=1e-9)
        np.testing.assert_allclose(boxes, np.tile(TRUTH, (4, 1)), atol=1e-9)
        np.testing.assert_allclose(tracker.state.previous_box, TRUTH, atol=1e-9)  # fed back
    else:
        assert stage is None
        np.testing.assert_allclose(boxes[-1], apply_offset(TRUTH, BIAS), atol=1e-9)


def test_calibrated_lockstep_equals_one_object_trackers(toy_dataset, tiny_config):
    cfg = configured(tiny_config, "tracker.calibration.enabled=true")
    torch.manual_seed(0)
    model = MCSTN(cfg.model).eval()
    tracklets = toy_dataset.tracklets
    batched = track_lockstep(model, cfg, toy_dataset, tracklets, batch_size=2, progress=False)
    single = track_sequential(
        lambda: Tracker(model, cfg), cfg, toy_dataset, tracklets, progress=False
    )
    plain = track_lockstep(model, tiny_config, toy_dataset, tracklets, progress=False)
    by_id = {r.tracklet.id: r for r in batched.runs}
    plain_by_id = {r.tracklet.id: r for r in plain.runs}
    differs = False
    for run in single.runs:
        boxes = np.stack(run.boxes)
        np.testing.assert_allclose(boxes, np.stack(by_id[run.tracklet.id].boxes), atol=1e-4)
        differs |= not np.allclose(boxes, np.stack(plain_by_id[run.tracklet.id].boxes))
    assert differs  # calibration changed the predictions of an untrained network


def test_objects_with_few_first_points_are_not_calibrated(tiny_config, monkeypatch):
    monkeypatch.setattr(network_module, "predict_boxes", _biased_oracle)
    rng = np.random.default_rng(0)
    scan = _static_scan(rng)  # 500 points inside the box
    for min_points, calibrated in ((400, True), (500, True), (501, False), (600, False)):
        cfg = configured(
            tiny_config,
            "tracker.calibration.enabled=true",
            f"tracker.calibration.min_points={min_points}",
        )
        tracker = Tracker(MCSTN(cfg.model), tiny_config, tracker_config=cfg.tracker)
        tracker.init(scan, TRUTH)
        assert tracker.state.box_points == 500
        assert (tracker.state.stage("calibration") is not None) is calibrated
