"""Objects too sparse for the network are followed by registration (design §3.6)."""

from dataclasses import replace

import numpy as np
import torch

from mcstn.geometry import points_in_box
from mcstn.model import MCSTN
from mcstn.tracking import Tracker
from mcstn.tracking.lockstep import track_lockstep, track_sequential
from mcstn.tracking.registration_beside import follows_by_registration
from mcstn.tracking.registration_tracker import RegistrationTracker


def _model(cfg):
    torch.manual_seed(0)
    return MCSTN(cfg.model).eval()


def _with_threshold(cfg, points: int):
    return replace(cfg, tracker=replace(cfg.tracker, registration_below_points=points))


class ThinnedFirst:
    """The toy dataset with tracklet 0's object thinned to a few points in every scan."""

    def __init__(self, dataset, keep: int = 6) -> None:
        self.inner, self.keep = dataset, keep
        self.tracklets = dataset.tracklets
        self.name = dataset.name

    def load_points(self, tracklet, index):
        points = self.inner.load_points(tracklet, index)
        if tracklet.id != self.tracklets[0].id:
            return points
        inside = points_in_box(points[:, :3], tracklet.boxes[index], scale=1.1)
        keep = np.flatnonzero(inside)[: self.keep]
        return np.concatenate([points[~inside], points[keep]])


def test_threshold_counts_the_given_box_points(toy_dataset, tiny_config):
    tracklet = toy_dataset.tracklets[0]
    points = toy_dataset.load_points(tracklet, 0)[:, :3]
    inside = int(points_in_box(points, tracklet.boxes[0]).sum())
    assert inside > 50
    for threshold, expected in [(0, False), (inside, False), (inside + 1, True)]:
        cfg = _with_threshold(tiny_config, threshold).tracker
        assert follows_by_registration(points, tracklet.boxes[0], cfg) is expected


def test_sparse_object_is_tracked_exactly_as_the_registration_tracker(toy_dataset, tiny_config):
    """Below the threshold the tracker's boxes are the registration tracker's, bit for bit,
    and the network is never asked (a model that fails when called proves it)."""

    class Unusable(torch.nn.Module):
        def forward(self, *args):
            raise AssertionError("the network ran for an object registration follows")

    cfg = _with_threshold(tiny_config, 10**6)
    tracklets = toy_dataset.tracklets
    ours = track_sequential(lambda: Tracker(Unusable(), cfg), cfg, toy_dataset, tracklets, False)
    reference = track_sequential(RegistrationTracker, cfg, toy_dataset, tracklets, False)
    for a, b in zip(ours.runs, reference.runs):
        np.testing.assert_array_equal(np.stack(a.boxes), np.stack(b.boxes))
        assert a.no_points == b.no_points
    lockstep = track_lockstep(Unusable(), cfg, toy_dataset, tracklets, progress=False)
    by_id = {r.tracklet.id: r for r in lockstep.runs}
    for b in reference.runs:
        np.testing.assert_array_equal(np.stack(by_id[b.tracklet.id].boxes), np.stack(b.boxes))


def test_lockstep_mixes_registration_and_network_like_one_by_one(toy_dataset, tiny_config):
    dataset = ThinnedFirst(toy_dataset)
    cfg, model = _with_threshold(tiny_config, 20), _model(tiny_config)
    tracklets = dataset.tracklets
    batched = track_lockstep(model, cfg, dataset, tracklets, batch_size=3, progress=False)
    one_by_one = track_sequential(lambda: Tracker(model, cfg), cfg, dataset, tracklets, False)
    plain = track_lockstep(model, tiny_config, dataset, tracklets, batch_size=3, progress=False)
    by_id = {r.tracklet.id: r for r in batched.runs}
    for run in one_by_one.runs:
        np.testing.assert_allclose(
            np.stack(run.boxes), np.stack(by_id[run.tracklet.id].boxes), atol=1e-4
        )
    # tracklet 0 (6 points) went to registration, the others stayed with the network
    plain_by_id = {r.tracklet.id: r for r in plain.runs}
    for tracklet in tracklets:
        same = np.allclose(
            np.stack(by_id[tracklet.id].boxes), np.stack(plain_by_id[tracklet.id].boxes), atol=1e-4
        )
        assert same is (tracklet.id != tracklets[0].id)


def test_empty_scan_is_lost_with_no_points(toy_dataset, tiny_config):
    cfg = _with_threshold(tiny_config, 10**6)
    tracker = Tracker(_model(tiny_config), cfg)
    tracklet = toy_dataset.tracklets[0]
    tracker.init(toy_dataset.load_points(tracklet, 0), tracklet.boxes[0])
    result = tracker.track(np.zeros((0, 3), np.float32))
    assert result.lost and result.no_points and result.score == 0.0
    np.testing.assert_allclose(result.box, tracklet.boxes[0])  # kept where it was
    assert len(tracker.state.history) == 2
