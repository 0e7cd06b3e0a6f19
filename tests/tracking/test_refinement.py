"""Refinement by the first scan's points (design §3.7)."""

import numpy as np
import pytest

from mcstn.geometry import apply_offset, box_offset
from mcstn.tracking import Tracker
from mcstn.tracking.lockstep import track_lockstep, track_sequential
from mcstn.tracking.stages.refinement import FirstScanRefiner, RefinementSettings

from .runs import assert_same_boxes, configured, seeded_model, step_with_network_box
from .test_registration import SIZE, car_points, scene

BOX = np.array([12.0, -3.0, -0.9, *SIZE, 0.4])


def _scans(rng, motion=(0.8, 0.3, 0.02, 0.06)):
    """The first scan at BOX and the next one with the car moved by ``motion`` (box frame)."""
    local = car_points(rng)
    moved = apply_offset(BOX, np.asarray(motion))
    return scene(rng, BOX, local), scene(rng, moved, car_points(rng)), moved


def test_a_displaced_box_is_moved_onto_the_object(rng):
    first, second, truth = _scans(rng)
    refiner = FirstScanRefiner(first, BOX, RefinementSettings())
    assert refiner.usable and 10 <= len(refiner.object_points) <= 400
    assert refiner.object_points[:, 2].min() > -SIZE[2] / 2 + 0.25  # the road is left out
    for error in ([0.3, 0.0, 0.0, 0.0], [-0.2, 0.15, 0.1, 0.05], [0.0, -0.25, 0.0, -0.08]):
        guess = apply_offset(truth, np.asarray(error))
        refined = refiner.refine(second, guess)
        offset = box_offset(refined[None], truth[None])[0]
        assert np.hypot(*offset[:2]) < 0.05 and abs(offset[2]) < 0.05 and abs(offset[3]) < 0.02
        np.testing.assert_array_equal(refined[3:6], guess[3:6])  # the size stays


def test_the_box_stays_without_a_clearly_better_fit(rng):
    first, second, truth = _scans(rng)
    refiner = FirstScanRefiner(first, BOX, RefinementSettings())
    empty = second[np.hypot(second[:, 0] - truth[0], second[:, 1] - truth[1]) > 6]
    guess = apply_offset(truth, np.array([0.2, 0.0, 0.0, 0.0]))
    np.testing.assert_array_equal(refiner.refine(empty, guess), guess)  # nothing to fit
    far = RefinementSettings(max_shift=0.05)  # the fit lies farther than allowed
    np.testing.assert_array_equal(FirstScanRefiner(first, BOX, far).refine(second, guess), guess)
    strict = RefinementSettings(fit_margin=10_000)  # no fit is that much better
    np.testing.assert_array_equal(FirstScanRefiner(first, BOX, strict).refine(second, guess), guess)


def test_too_few_first_scan_points_turn_it_off(rng):
    first, _, _ = _scans(rng)
    far_away = BOX.copy()
    far_away[:2] += 30.0
    assert not FirstScanRefiner(first, far_away, RefinementSettings()).usable


def test_the_clearance_leaves_the_lower_points_out(rng, tiny_config):
    """``tracker.refinement.clearance_m`` reaches the refiner: no kept point lies lower."""
    first, _, _ = _scans(rng)
    model = seeded_model(tiny_config)
    lowest = []
    for clearance in (0.25, 0.9):
        cfg = configured(_refined(tiny_config, 10), f"tracker.refinement.clearance_m={clearance}")
        tracker = Tracker(model, cfg)
        tracker.init(first, BOX)
        refiner = tracker.state.stage("refinement").refiner
        assert refiner.settings.ground_clearance == clearance
        lowest.append(refiner.object_points[:, 2].min() + SIZE[2] / 2)  # above bottom
    assert 0.25 < lowest[0] < 0.35 and 0.9 < lowest[1] < 1.0  # the car's points start there


def _refined(cfg, dense_points: int, max_shift: float = 0.6):
    return configured(
        cfg,
        "tracker.refinement.enabled=true",
        f"tracker.dense_points={dense_points}",
        f"tracker.refinement.max_shift_m={max_shift}",
    )


def test_tracker_refines_only_dense_objects(toy_dataset, tiny_config):
    assert not tiny_config.tracker.refinement.enabled  # off unless configured
    model = seeded_model(tiny_config)
    tracklet = toy_dataset.tracklets[0]
    points = toy_dataset.load_points(tracklet, 0)
    tracker = Tracker(model, tiny_config)
    tracker.init(points, tracklet.boxes[0])
    assert tracker.state.stage("refinement") is None
    count = tracker.state.box_points
    for threshold, on in ((50, True), (count, True), (count + 1, False), (10_000, False)):
        tracker = Tracker(model, _refined(tiny_config, threshold))
        tracker.init(points, tracklet.boxes[0])
        assert (tracker.state.stage("refinement") is not None) == on


def test_a_tracking_step_refines_the_networks_box(toy_dataset, tiny_config, monkeypatch):
    """The box a step reports is the network's box refined: from 0.3 m off onto the toy car."""
    tracklet = toy_dataset.tracklets[0]
    tracker = Tracker(seeded_model(tiny_config), _refined(tiny_config, 50))
    truth = tracklet.boxes[1]
    off = apply_offset(truth, np.array([0.3, -0.2, 0.0, 0.05]))
    result = step_with_network_box(tracker, toy_dataset, tracklet, off, monkeypatch)
    assert np.hypot(*(result.box[:2] - truth[:2])) < 0.05
    np.testing.assert_array_equal(tracker.state.previous_box, result.box)  # fed back


def test_lockstep_equals_one_by_one_with_refinement(toy_dataset, tiny_config):
    model = seeded_model(tiny_config)
    cfg = _refined(tiny_config, 50, max_shift=2.0)
    tracklets = toy_dataset.tracklets
    plain = track_sequential(
        lambda: Tracker(model, tiny_config), cfg, toy_dataset, tracklets, False
    )
    refined = track_sequential(lambda: Tracker(model, cfg), cfg, toy_dataset, tracklets, False)
    batched = track_lockstep(model, cfg, toy_dataset, tracklets, batch_size=2, progress=False)
    assert_same_boxes(refined.runs, batched.runs)
    moved = [
        not np.allclose(np.stack(a.boxes), np.stack(b.boxes))
        for a, b in zip(plain.runs, refined.runs)
    ]
    assert any(moved)  # the refinement changed boxes


def test_more_starts_keep_the_one_that_fits_best(rng):
    """From a box farther off than the allowed move ICP cannot reach the car; from a second
    start near it, it does, and that start's result fits best."""
    first, second, truth = _scans(rng)
    refiner = FirstScanRefiner(first, BOX, RefinementSettings(max_shift=0.35))
    far = apply_offset(truth, np.array([0.5, 0.0, 0.0, 0.0]))
    near = apply_offset(truth, np.array([-0.25, 0.1, 0.0, 0.0]))
    alone = refiner.refine(second, far)
    assert np.hypot(*(alone[:2] - truth[:2])) > 0.15
    best = refiner.refine(second, far, starts=np.stack([far, near]))
    assert np.hypot(*(best[:2] - truth[:2])) < 0.05
    np.testing.assert_array_equal(best[3:6], far[3:6])
    # starts that are the box itself change nothing
    same = refiner.refine(second, near, starts=near[None])
    np.testing.assert_allclose(same, refiner.refine(second, near), atol=1e-9)


def _jump_step(rng, tiny_config, monkeypatch, jump_m: float, car_moved: bool):
    """One step whose network answers a box 3 m to the side: the car stayed at BOX and a
    sparse object stands there (or the car itself moved there, ``car_moved``)."""
    from .runs import answering

    first = scene(rng, BOX, car_points(rng))
    aside = apply_offset(BOX, np.array([0.0, 3.0, 0.0, 0.0]))
    if car_moved:
        second = scene(rng, aside, car_points(rng))
    else:
        sparse = car_points(rng)[::6] * np.array([0.6, 0.8, 1.0])  # a smaller thing
        second = np.concatenate([scene(rng, BOX, car_points(rng)), scene(rng, aside, sparse, 0)])
    cfg = configured(_refined(tiny_config, 10), f"tracker.refinement.jump_m={jump_m}")
    tracker = Tracker(seeded_model(cfg), cfg)
    tracker.init(first, BOX)
    answering(monkeypatch, aside)
    return tracker.track(second).box, aside


def test_the_jump_check_keeps_the_car_where_it_stood(rng, tiny_config, monkeypatch):
    box, aside = _jump_step(rng, tiny_config, monkeypatch, 0.0, car_moved=False)
    assert np.hypot(*(box[:2] - aside[:2])) < 0.7  # off: the network's box (refined) stays
    box, _ = _jump_step(rng, tiny_config, monkeypatch, 0.5, car_moved=False)
    assert np.hypot(*(box[:2] - BOX[:2])) < 0.05  # on: the car where it stood


def test_the_jump_check_follows_a_car_that_moved(rng, tiny_config, monkeypatch):
    box, aside = _jump_step(rng, tiny_config, monkeypatch, 0.5, car_moved=True)
    assert np.hypot(*(box[:2] - aside[:2])) < 0.05


def test_the_jump_check_refuses_impossible_settings():
    from mcstn.config.tracker import RefinementConfig
    from mcstn.errors import ConfigError

    for jump_m, ratio in ((-0.1, 1.2), (0.5, 0.4), (0.5, float("nan"))):
        with pytest.raises(ConfigError, match="jump"):
            RefinementConfig(jump_m=jump_m, jump_ratio=ratio).validate()
