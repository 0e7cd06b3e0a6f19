"""Symmetric views of a network step (design §3.10): a pull that does not turn with the car
cancels, a view that found another peak is left out, and with every view a box and the same
box turned half a turn (its front called its back) are tracked exactly alike."""

import numpy as np

from mcstn.config import TrackerConfig
from mcstn.geometry import VIEWS, view_offsets
from mcstn.tracking import Tracker
from mcstn.tracking.views import combine_views, configured_views

from .runs import configured, seeded_model

ALL = list(VIEWS.values())


def _answers(truth: np.ndarray, bias: np.ndarray, views) -> np.ndarray:
    """(K*B, 4): every view answers the truth seen in it, plus a pull fixed in its own frame."""
    return np.concatenate([view_offsets(truth, *view) + bias for view in views])


def test_a_pull_fixed_in_the_networks_frame_cancels():
    truth = np.array([[0.4, -0.2, 0.05, 0.1], [-1.0, 0.3, 0.0, -0.2]])  # (B, 4)
    bias = np.array([0.16, 0.05, 0.02, 0.03])  # along the car, across it, up, yaw
    scores = np.arange(8, dtype=np.float32)
    combined, kept = combine_views(_answers(truth, bias, ALL), scores, ALL, agree_m=0.5)
    np.testing.assert_allclose(combined, truth + [0, 0, 0.02, 0], atol=1e-12)  # z stays
    np.testing.assert_array_equal(kept, scores[:2])  # the step's own view's scores
    half = [VIEWS["identity"], VIEWS["half_turn"]]
    combined, _ = combine_views(_answers(truth, bias, half), scores[:4], half, agree_m=0.5)
    np.testing.assert_allclose(combined, truth + [0, 0, 0.02, 0.03], atol=1e-12)  # yaw stays


def test_a_view_that_found_another_peak_is_left_out():
    truth = np.zeros((1, 4))
    answers = _answers(truth, np.zeros(4), ALL)
    answers[1, :2] = (-3.0, 0.0)  # the half turn's answer lies 3 m from the step's own
    answers[2, :2] = (0.0, -0.2)  # the mirror's 0.2 m: averaged (-0.2 -> +0.2 turned back)
    combined, _ = combine_views(answers, np.ones(4), ALL, agree_m=0.5)
    np.testing.assert_allclose(combined[0, :2], [0.0, 0.2 / 3], atol=1e-12)


def test_the_views_a_config_asks_for():
    tracker = TrackerConfig()
    assert configured_views(tracker) == [VIEWS["identity"]]
    tracker.views.enabled = True
    assert configured_views(tracker) == ALL
    tracker.views.mirror = False
    assert configured_views(tracker) == [VIEWS["identity"], VIEWS["half_turn"]]
    tracker.network_only = True  # the network alone is the network's own view
    assert configured_views(tracker) == [VIEWS["identity"]]


def _track(model, cfg, dataset, tracklet, turn: bool) -> np.ndarray:
    """Boxes (T-1, 7) of ``tracklet``, its first box given as it is or turned half a turn
    (the same box, its front called its back; the boxes come back in the given convention)."""
    first = tracklet.boxes[0].copy()
    first[6] += np.pi if turn else 0.0
    tracker = Tracker(model, cfg)
    tracker.init(dataset.load_points(tracklet, 0), first, seed=0)
    scans = (dataset.load_points(tracklet, i) for i in range(1, len(tracklet)))
    boxes = np.stack([tracker.track(scan).box for scan in scans])
    boxes[:, 6] -= np.pi if turn else 0.0
    return boxes


def test_with_every_view_a_box_and_its_half_turn_track_alike(toy_dataset, tiny_config):
    tracklet = toy_dataset.tracklets[0]
    for views, equivariant in (("false", False), ("true", True)):
        agree = "tracker.views.agree_m=50"
        cfg = configured(tiny_config, f"tracker.views.enabled={views}", agree)
        model = seeded_model(cfg)
        plain = _track(model, cfg, toy_dataset, tracklet, turn=False)
        turned = _track(model, cfg, toy_dataset, tracklet, turn=True)
        gap = np.abs(plain[:, :6] - turned[:, :6]).max()
        yaw_gap = np.abs(np.angle(np.exp(1j * (plain[:, 6] - turned[:, 6])))).max()
        if equivariant:  # the same four questions asked in another order
            assert gap < 1e-4 and yaw_gap < 1e-5
        else:  # one view: an untrained network reads front and back differently
            assert gap > 1e-3


def test_refinement_starts_from_each_view_that_agrees(toy_dataset, tiny_config, monkeypatch):
    """With ``views.refine_each`` the refiner gets the own view's box and the other agreeing
    views' boxes as starts (three more with all four views); without it, their mean alone."""
    from mcstn.tracking.stages.refinement import FirstScanRefiner

    calls = []
    plain = FirstScanRefiner.refine_scored

    def recording(self, points, box, window=None, starts=None, scored=True):
        calls.append((np.array(box), None if starts is None else np.array(starts)))
        return plain(self, points, box, window, starts, scored)

    monkeypatch.setattr(FirstScanRefiner, "refine_scored", recording)
    tracklet = toy_dataset.tracklets[0]
    on = ("tracker.views.enabled=true", "tracker.views.agree_m=50")
    refined = ("tracker.refinement.enabled=true", "tracker.dense_points=1")
    boxes = {}
    for each in (False, True):
        cfg = configured(tiny_config, *on, *refined, f"tracker.views.refine_each={each}")
        tracker = Tracker(seeded_model(cfg), cfg)
        tracker.init(toy_dataset.load_points(tracklet, 0), tracklet.boxes[0], seed=0)
        calls.clear()
        boxes[each] = tracker.track(toy_dataset.load_points(tracklet, 1)).box
        ((start, starts),) = calls
        if each:
            assert starts is not None and starts.shape == (3, 7)
            assert not np.allclose(start[:2], starts[:, :2].mean(0))  # the own view, not a mean
        else:
            assert starts is None
    assert not np.allclose(boxes[False], boxes[True])
