"""Helpers shared by the tracking tests: comparing the runs of two ways to track, and one
tracking step with a network answer chosen by the test."""

import numpy as np
import torch

from mcstn.config import ExperimentConfig, from_dict, merge_overrides, to_dict
from mcstn.model import MCSTN
from mcstn.tracking import Tracker
from mcstn.tracking import network as network_module


def configured(cfg: ExperimentConfig, *overrides: str) -> ExperimentConfig:
    """``cfg`` with ``key.path=value`` overrides (``"tracker.calibration.enabled=true"``)."""
    return from_dict(ExperimentConfig, merge_overrides(to_dict(cfg), list(overrides)))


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


def answering(monkeypatch, box, score: float = 0.9) -> None:
    """Make every network step answer ``box`` (7,) with ``score`` (the pipeline's stages then
    act on that answer)."""

    def answer(model, model_cfg, inputs, device, precision="fp32", generator=None, heads=None):
        return np.tile(np.asarray(box, dtype=np.float64), (len(inputs), 1)), np.full(
            len(inputs), score, dtype=np.float32
        )

    monkeypatch.setattr(network_module, "predict_boxes", answer)


def step_with_network_box(
    tracker: Tracker, dataset, tracklet, network_box, monkeypatch, timestamp=None
):
    """Start ``tracker`` on ``tracklet``'s first scan (at time 0 when ``timestamp`` is given),
    then one step on its second scan (at ``timestamp``) in which the network answers
    ``network_box`` (7,) with score 0.9: what the test-time stages make of that answer."""
    tracker.init(
        dataset.load_points(tracklet, 0),
        tracklet.boxes[0],
        timestamp=None if timestamp is None else 0.0,
    )
    answering(monkeypatch, network_box)
    return tracker.track(dataset.load_points(tracklet, 1), timestamp)


def after_a_turning_step(last: np.ndarray):
    """(the step's context with ``last`` (7,) as the previous box and no scan points, the
    sensor's motion (4, 4) since it): a sensor that drove 1 m and turned 0.1 rad."""
    from mcstn.data.poses import planar_poses
    from mcstn.tracking.stages.base import StepContext

    before_pose, now_pose = planar_poses(np.array([[0.0, 0, 0, 0], [1.0, 0, 0, 0.1]]))
    motion = np.linalg.inv(now_pose) @ before_pose
    context = StepContext(
        points=np.zeros((0, 3), np.float32),
        window=None,
        timestamp=None,
        elapsed=1.0,
        velocity=np.zeros(4),
        previous_box=last,
        expected_centre=last[:2],
        ego_motion=motion,
    )
    return context, motion


def registration_beside(cfg, score: float, lost_score: float = 0.0, *more: str):
    """``cfg`` with registration beside the network below ``score`` and frames lost below
    ``lost_score`` (plus ``more`` overrides)."""
    return configured(
        cfg,
        "tracker.registration.enabled=true",
        f"tracker.registration.below_score={score}",
        f"tracker.lost.min_score={lost_score}",
        *more,
    )
