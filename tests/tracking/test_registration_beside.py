"""Objects too sparse for the network are followed by registration (design §3.6)."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from mcstn.geometry import points_in_box
from mcstn.tracking import Tracker
from mcstn.tracking.lockstep import track_lockstep, track_sequential
from mcstn.tracking.registration_tracker import RegistrationTracker
from mcstn.tracking.streams import ObjectStreams

from .runs import (
    after_a_turning_step,
    assert_same_boxes,
    configured,
    registration_beside,
    seeded_model,
)


def _with_threshold(cfg, points: int):
    """Registration alone below ``points`` first-box points."""
    return configured(
        cfg,
        "tracker.registration_alone.enabled=true",
        f"tracker.registration_alone.below_points={points}",
    )


class Thinned:
    """The toy dataset with objects thinned to ``keep`` points in every scan: tracklet 0's
    only, or every one's (``every``)."""

    def __init__(self, dataset, keep: int = 6, every: bool = False) -> None:
        self.inner, self.keep, self.every = dataset, keep, every
        self.tracklets = dataset.tracklets
        self.name = dataset.name

    def load_points(self, tracklet, index):
        points = self.inner.load_points(tracklet, index)
        if not self.every and tracklet.id != self.tracklets[0].id:
            return points
        inside = points_in_box(points[:, :3], tracklet.boxes[index], scale=1.1)
        keep = np.flatnonzero(inside)[: self.keep]
        return np.concatenate([points[~inside], points[keep]])


def test_threshold_counts_the_given_box_points(toy_dataset, tiny_config):
    tracklet = toy_dataset.tracklets[0]
    points = toy_dataset.load_points(tracklet, 0)[:, :3]
    inside = int(points_in_box(points, tracklet.boxes[0]).sum())
    assert inside > 50
    model = seeded_model(tiny_config)
    for threshold, alone in [(0, False), (inside, False), (inside + 1, True)]:
        tracker = Tracker(model, _with_threshold(tiny_config, threshold))
        tracker.init(points, tracklet.boxes[0])
        assert tracker.state.box_points == inside
        assert tracker.state.network_follows is not alone
        names = [stage.name for stage in tracker.state.stages]
        assert names == (["registration_alone"] if alone else [])


class StageSeeded(RegistrationTracker):
    """The registration tracker drawing from the stream the pipeline gives the stage
    ``registration_alone`` of an object with this seed (design §3.2)."""

    def init(self, points, box, seed=None) -> None:
        super().init(points, box, seed=ObjectStreams(seed).stage("registration_alone"))


def test_sparse_object_is_tracked_exactly_as_the_registration_tracker(toy_dataset, tiny_config):
    """Below the threshold the tracker's boxes are the registration tracker's, bit for bit
    (seeded with the stage's stream), and the network is never asked (a model that fails
    when called proves it)."""

    class Unusable(torch.nn.Module):
        def forward(self, *args):
            raise AssertionError("the network ran for an object registration follows")

    cfg = _with_threshold(tiny_config, 10**6)
    tracklets = toy_dataset.tracklets
    ours = track_sequential(lambda: Tracker(Unusable(), cfg), cfg, toy_dataset, tracklets, False)
    reference = track_sequential(StageSeeded, cfg, toy_dataset, tracklets, False)
    for a, b in zip(ours.runs, reference.runs):
        np.testing.assert_array_equal(np.stack(a.boxes), np.stack(b.boxes))
        assert a.no_points == b.no_points
    lockstep = track_lockstep(Unusable(), cfg, toy_dataset, tracklets, progress=False)
    by_id = {r.tracklet.id: r for r in lockstep.runs}
    for b in reference.runs:
        np.testing.assert_array_equal(np.stack(by_id[b.tracklet.id].boxes), np.stack(b.boxes))


def test_lockstep_mixes_registration_and_network_like_one_by_one(toy_dataset, tiny_config):
    dataset = Thinned(toy_dataset)
    cfg, model = _with_threshold(tiny_config, 20), seeded_model(tiny_config)
    tracklets = dataset.tracklets
    batched = track_lockstep(model, cfg, dataset, tracklets, batch_size=3, progress=False)
    one_by_one = track_sequential(lambda: Tracker(model, cfg), cfg, dataset, tracklets, False)
    plain = track_lockstep(model, tiny_config, dataset, tracklets, batch_size=3, progress=False)
    assert_same_boxes(one_by_one.runs, batched.runs)
    # tracklet 0 (6 points) went to registration, the others stayed with the network
    by_id = {r.tracklet.id: r for r in batched.runs}
    plain_by_id = {r.tracklet.id: r for r in plain.runs}
    for tracklet in tracklets:
        same = np.allclose(
            np.stack(by_id[tracklet.id].boxes), np.stack(plain_by_id[tracklet.id].boxes), atol=1e-4
        )
        assert same is (tracklet.id != tracklets[0].id)


def test_empty_scan_is_lost_with_no_points(toy_dataset, tiny_config):
    cfg = _with_threshold(tiny_config, 10**6)
    tracker = Tracker(seeded_model(tiny_config), cfg)
    tracklet = toy_dataset.tracklets[0]
    tracker.init(toy_dataset.load_points(tracklet, 0), tracklet.boxes[0])
    result = tracker.track(np.zeros((0, 3), np.float32))
    assert result.lost and result.no_points and result.score == 0.0
    np.testing.assert_allclose(result.box, tracklet.boxes[0])  # kept where it was
    assert len(tracker.state.history) == 2


def test_off_by_default(toy_dataset, tiny_config):
    assert not tiny_config.tracker.registration.enabled
    assert not tiny_config.tracker.registration_alone.enabled
    tracker = Tracker(seeded_model(tiny_config), tiny_config)
    tracklet = toy_dataset.tracklets[0]
    tracker.init(toy_dataset.load_points(tracklet, 0), tracklet.boxes[0])
    assert tracker.state.stages == [] and tracker.state.network_follows


def test_every_frame_below_the_score_is_the_registration_trackers(toy_dataset, tiny_config):
    """A threshold above any score hands every frame to registration: the boxes are those of
    the registration tracker alone (objects of 150 points: its template holds under 200, so
    it draws nothing, and the reference tracker's other seed does not matter)."""
    dataset = Thinned(toy_dataset, keep=150, every=True)
    cfg = registration_beside(tiny_config, 2.0)
    model = seeded_model(tiny_config)
    tracklets = dataset.tracklets
    ours = track_sequential(lambda: Tracker(model, cfg), cfg, dataset, tracklets, False)
    reference = track_sequential(RegistrationTracker, cfg, dataset, tracklets, False)
    for a, b in zip(ours.runs, reference.runs):
        np.testing.assert_allclose(np.stack(a.boxes), np.stack(b.boxes), atol=1e-9)
        assert not np.allclose(np.stack(a.boxes), np.stack(a.tracklet.boxes))  # not the truth
    tracker = Tracker(model, cfg)
    tracklet = tracklets[0]
    tracker.init(dataset.load_points(tracklet, 0), tracklet.boxes[0])
    assert 8 <= len(tracker.state.stage("registration").registration.template) < 200


def test_lockstep_equals_one_by_one_with_both_sources(toy_dataset, tiny_config):
    model = seeded_model(tiny_config)
    tracklets = toy_dataset.tracklets
    plain = track_lockstep(model, tiny_config, toy_dataset, tracklets, progress=False)
    threshold = float(np.median(np.concatenate([r.scores[1:] for r in plain.runs])))
    cfg = registration_beside(tiny_config, threshold)
    batched = track_lockstep(model, cfg, toy_dataset, tracklets, batch_size=2, progress=False)
    one_by_one = track_sequential(lambda: Tracker(model, cfg), cfg, toy_dataset, tracklets, False)
    by_id = {r.tracklet.id: r for r in batched.runs}
    replaced = kept = 0
    for run in one_by_one.runs:
        other = by_id[run.tracklet.id]
        np.testing.assert_allclose(np.stack(run.boxes), np.stack(other.boxes), atol=1e-4)
        below = np.asarray(run.scores[1:]) < threshold
        replaced, kept = replaced + below.sum(), kept + (~below).sum()
    assert replaced > 0 and kept > 0  # both the network's and registration's boxes were used


def test_a_registered_frame_is_not_lost_for_its_low_score(toy_dataset, tiny_config):
    tracklet = toy_dataset.tracklets[0]
    points = [toy_dataset.load_points(tracklet, i) for i in range(3)]
    for cfg, lost in [
        (registration_beside(tiny_config, 2.0, 1.5), False),
        (registration_beside(tiny_config, 0, 1.5), True),
    ]:
        tracker = Tracker(seeded_model(tiny_config), cfg)
        tracker.init(points[0], tracklet.boxes[0])
        results = [tracker.track(p) for p in points[1:]]
        assert all(r.score < 1.5 for r in results)
        assert [r.lost for r in results] == [lost, lost]


def test_a_frame_registration_answered_but_lost_is_lost_at_any_score_threshold(
    toy_dataset, tiny_config
):
    """Design §3.4: lost comes from the source that answered. The scan holds only road points:
    the network's search region is not empty, registration finds nothing above the road and
    loses the object; with ``lost.min_score`` 0 (no score is lost) the frame is lost still."""
    tracklet = toy_dataset.tracklets[0]
    first = toy_dataset.load_points(tracklet, 0)
    road = first[first[:, 2] < -1.6]
    tracker = Tracker(seeded_model(tiny_config), registration_beside(tiny_config, 2.0, 0.0))
    tracker.init(first, tracklet.boxes[0])
    result = tracker.track(road)
    assert not result.no_points and result.search_points > 0
    assert result.source == "registration" and result.lost
    assert result.lost_reason == "registration_lost"


class StillObjects:
    """The toy dataset's objects standing still at their first box: 30 points each."""

    def __init__(self, dataset) -> None:
        self.inner = Thinned(dataset, keep=30, every=True)
        self.tracklets = [
            replace(t, boxes=np.repeat(t.boxes[:1], len(t.boxes), 0)) for t in dataset.tracklets
        ]
        self.name = dataset.name

    def load_points(self, tracklet, index):
        return self.inner.load_points(tracklet, 0)  # the same scan: nothing moves


def _compared(cfg, dense_points: int, *more: str):
    """Registration compared every frame for objects below ``dense_points`` first-box points."""
    return configured(
        cfg,
        "tracker.registration.enabled=true",
        "tracker.registration.compare_sparse=true",
        f"tracker.dense_points={dense_points}",
        *more,
    )


def test_compared_sparse_still_objects_take_the_registered_box(toy_dataset, tiny_config):
    """An untrained network wanders off still, sparse objects; compared every frame,
    registration's box (still, better fit) holds them; above the threshold nothing changes."""
    dataset, model = StillObjects(toy_dataset), seeded_model(tiny_config)

    def centre_errors(cfg):
        return _centre_errors(model, cfg, dataset)

    plain, compared = centre_errors(tiny_config), centre_errors(_compared(tiny_config, 40))
    assert plain.mean() > 0.3 and compared.mean() < 0.05
    np.testing.assert_array_equal(centre_errors(_compared(tiny_config, 5)), plain)  # none < 5


def _centre_errors(model, cfg, dataset) -> np.ndarray:
    """BEV centre errors (m) of every frame of ``dataset``'s tracklets, tracked one by one."""
    tracklets = dataset.tracklets
    runs = track_sequential(lambda: Tracker(model, cfg), cfg, dataset, tracklets, False).runs
    return np.concatenate(
        [np.hypot(*(np.stack(r.boxes)[:, :2] - r.tracklet.boxes[:, :2]).T) for r in runs]
    )


def test_a_sparse_objects_jump_takes_registrations_still_box(toy_dataset, tiny_config):
    """``registration.jump_m``: where registration never fits clearly better, a network box
    that jumps away from the prediction still gives way to registration's still box."""
    dataset, model = StillObjects(toy_dataset), seeded_model(tiny_config)
    never_better = "tracker.registration.fit_margin=100000"
    off = _centre_errors(model, _compared(tiny_config, 40, never_better), dataset)
    jump = "tracker.registration.jump_m=0.05"
    on = _centre_errors(model, _compared(tiny_config, 40, never_better, jump), dataset)
    assert off.mean() > 0.3 and on.mean() < 0.1


def test_compared_lockstep_equals_one_by_one(toy_dataset, tiny_config):
    dataset = Thinned(toy_dataset, keep=30)  # tracklet 0 sparse (compared), the rest not
    cfg, model = _compared(tiny_config, 40), seeded_model(tiny_config)
    tracklets = dataset.tracklets
    batched = track_lockstep(model, cfg, dataset, tracklets, batch_size=3, progress=False)
    one_by_one = track_sequential(lambda: Tracker(model, cfg), cfg, dataset, tracklets, False)
    assert_same_boxes(one_by_one.runs, batched.runs)


def test_a_stage_that_changes_no_box_leaves_every_box_bit_equal(toy_dataset, tiny_config):
    """Registration compared every frame but never accepted (it must leave the object within
    a negative distance): it runs, thins and draws from its own stream each frame, and every
    box, score and flag is bit-equal to the network's alone, one by one and in lockstep."""
    model, tracklets = seeded_model(tiny_config), toy_dataset.tracklets
    cfg = _compared(tiny_config, 10**6, "tracker.registration.still_m=-1.0")

    def one_by_one(config):
        return track_sequential(lambda: Tracker(model, config), cfg, toy_dataset, tracklets, False)

    def batched(config):
        return track_lockstep(model, config, toy_dataset, tracklets, batch_size=3, progress=False)

    for track in (one_by_one, batched):  # a batch of 3 rounds otherwise than one of 1
        plain, beside = track(tiny_config), track(cfg)
        by_id = {r.tracklet.id: r for r in beside.runs}
        for run in plain.runs:
            other = by_id[run.tracklet.id]
            np.testing.assert_array_equal(np.stack(run.boxes), np.stack(other.boxes))
            assert run.scores == other.scores and run.no_points == other.no_points
    tracker = Tracker(model, cfg)
    tracker.init(toy_dataset.load_points(tracklets[0], 0), tracklets[0].boxes[0])
    stage = tracker.state.stage("registration")
    fresh = tracker.state.streams.stage("registration").bit_generator.state
    assert stage.compares and stage.registration.rng.bit_generator.state != fresh  # it drew


def test_a_jumped_box_may_measure_registrations_stillness_from_the_expected_position():
    """``jump_still_from``: "last" measures from registration's last box, "expected" (for a
    jumped network box only) from where the jump checks expect the object."""
    from types import SimpleNamespace

    from mcstn.config.tracker import RegistrationConfig
    from mcstn.errors import ConfigError
    from mcstn.tracking.stages.base import StepContext
    from mcstn.tracking.stages.registration_beside import RegistrationBesideStage

    last = np.array([10.0, 2.0, -0.9, 1.8, 4.2, 1.5, 0.0])
    context = StepContext(
        points=np.zeros((0, 3), np.float32),
        window=None,
        timestamp=None,
        elapsed=1.0,
        velocity=np.array([-1.0, 0.0, 0.0, 0.0]),  # a parked car behind a moving sensor
        previous_box=last,
        expected_centre=np.array([9.0, 2.0]),  # the last box moved on by the velocity
    )
    before = SimpleNamespace(box=last)
    reference = RegistrationBesideStage._still_reference
    for still_from, jumped, expected in (
        ("last", True, [10.0, 2.0]),
        ("expected", False, [10.0, 2.0]),
        ("expected", True, [9.0, 2.0]),  # the last box moved on by the velocity
    ):
        stage = SimpleNamespace(settings=RegistrationConfig(jump_still_from=still_from))
        np.testing.assert_allclose(reference(stage, before, context, jumped), expected)
    with pytest.raises(ConfigError, match="jump_still_from"):
        RegistrationConfig(jump_still_from="first").validate()


def test_with_world_stillness_a_parked_car_behind_a_moving_sensor_is_still():
    """``still_frame`` "world": registration's last box carried into this scan by the sensor's
    motion since it (a sensor that drove 1 m and turned 0.1 rad), where that motion is known;
    the last box as given otherwise, and with "sensor"."""
    from dataclasses import replace
    from types import SimpleNamespace

    from mcstn.config.tracker import RegistrationConfig
    from mcstn.errors import ConfigError
    from mcstn.tracking.stages.registration_beside import RegistrationBesideStage

    last = np.array([10.0, 2.0, -0.9, 1.8, 4.2, 1.5, 0.0])
    context, motion = after_a_turning_step(last)
    c, s = np.cos(0.1), np.sin(0.1)  # the parked car as the turned, moved sensor sees it
    parked_now = [c * 9.0 + s * 2.0, -s * 9.0 + c * 2.0]
    reference = RegistrationBesideStage._still_reference
    before = SimpleNamespace(box=last)
    for frame, given, expected in (
        ("world", context, parked_now),
        ("world", replace(context, ego_motion=None), [10.0, 2.0]),
        ("sensor", context, [10.0, 2.0]),
    ):
        stage = SimpleNamespace(settings=RegistrationConfig(still_frame=frame))
        np.testing.assert_allclose(reference(stage, before, given, False), expected, atol=1e-9)
    assert RegistrationBesideStage.reads_poses(
        SimpleNamespace(registration=RegistrationConfig(still_frame="world"))
    )
    with pytest.raises(ConfigError, match="still_frame"):
        RegistrationConfig(still_frame="map").validate()
