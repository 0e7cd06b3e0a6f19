"""Helpers shared by the tracking tests: comparing the runs of two ways to track, and one
tracking step with a network answer chosen by the test."""

import numpy as np
import torch

from mcstn.model import MCSTN
from mcstn.tracking import Tracker
from mcstn.tracking.state import check_points, step_inputs
from mcstn.tracking.tracker import finish_step


def assert_same_boxes(runs, other_runs, atol: float = 1e-4) -> None:
    """Every run of ``runs`` has the boxes of the run of ``other_runs`` with its tracklet."""
    by_id = {run.tracklet.id: run for run in other_runs}
    for run in runs:
        np.testing.assert_allclose(
            np.stack(run.boxes), np.stack(by_id[run.tracklet.id].boxes), atol=atol
        )


def seeded_model(cfg) -> MCSTN:
    """An untrained MCSTN of ``cfg.model``, the same weights every call (seed 0)."""
    torch.manual_seed(0)
    return MCSTN(cfg.model).eval()


def step_with_network_box(tracker: Tracker, dataset, tracklet, network_box, timestamp=None):
    """Start ``tracker`` on ``tracklet``'s first scan (at time 0 when ``timestamp`` is given),
    then finish one step on its second scan (at ``timestamp``) as if the network had answered
    ``network_box`` (7,) with score 0.9: what the test-time methods make of that answer."""
    tracker.init(
        dataset.load_points(tracklet, 0),
        tracklet.boxes[0],
        timestamp=None if timestamp is None else 0.0,
    )
    points = check_points(dataset.load_points(tracklet, 1))
    cfg = tracker.tracker_config
    inputs = step_inputs(
        tracker.state,
        points,
        tracker.settings,
        tracker.config.model,
        cfg.min_points,
        timestamp,
        cfg.frame_interval_s,
    )
    return finish_step(tracker.state, points, inputs, network_box, 0.9, cfg, tracker.settings)
