"""The height prior (design §3.9): a box's height change between scans is bounded."""

import numpy as np
import pytest

from mcstn.tracking import Tracker
from mcstn.tracking.lockstep import track_lockstep, track_sequential
from mcstn.tracking.stages.height_prior import limit_climb

from .runs import assert_same_boxes, configured, seeded_model, step_with_network_box

PREVIOUS = np.array([10.0, 2.0, -0.8, 1.8, 4.5, 1.6, 0.3])


def _moved(dx: float, dy: float, dz: float) -> np.ndarray:
    box = PREVIOUS.copy()
    box[:3] += (dx, dy, dz)
    return box


def test_a_small_climb_is_kept_as_it_is():
    box = _moved(0.0, 0.0, 0.009)
    assert limit_climb(box, PREVIOUS, 0.01, 0.03) is box


@pytest.mark.parametrize("dz", [0.5, -0.5])
def test_a_large_climb_is_cut_to_the_step(dz):
    limited = limit_climb(_moved(0.0, 0.0, dz), PREVIOUS, 0.01, 0.03)
    assert limited[2] == pytest.approx(PREVIOUS[2] + np.sign(dz) * 0.01)
    np.testing.assert_array_equal(np.delete(limited, 2), np.delete(_moved(0, 0, dz), 2))


def test_the_grade_allows_more_climb_the_farther_a_box_moved():
    # 3 m over the ground at a 3 % grade: 0.01 + 0.09 m; then 5 m (a 3-4-5 move)
    limited = limit_climb(_moved(3.0, 0.0, 0.5), PREVIOUS, 0.01, 0.03)
    assert limited[2] - PREVIOUS[2] == pytest.approx(0.01 + 0.03 * 3.0)
    limited = limit_climb(_moved(3.0, 4.0, 0.5), PREVIOUS, 0.01, 0.03)
    assert limited[2] - PREVIOUS[2] == pytest.approx(0.01 + 0.03 * 5.0)


def test_the_step_scales_with_the_frames_since_the_previous_box():
    limited = limit_climb(_moved(0.0, 0.0, 0.5), PREVIOUS, 0.01, 0.0, frames=4.0)
    assert limited[2] - PREVIOUS[2] == pytest.approx(0.04)
    limited = limit_climb(_moved(0.0, 0.0, 0.5), PREVIOUS, 0.01, 0.0, frames=0.5)
    assert limited[2] - PREVIOUS[2] == pytest.approx(0.01)  # never less than one frame's


def _climbing(cfg, step: float, grade: float = 0.0, *more: str):
    return configured(
        cfg,
        "tracker.height_prior.enabled=true",
        f"tracker.height_prior.step_m={step}",
        f"tracker.height_prior.grade={grade}",
        *more,
    )


def test_the_height_prior_is_off_unless_enabled(toy_dataset, tiny_config, monkeypatch):
    tracklet = toy_dataset.tracklets[0]
    high = tracklet.boxes[0].copy()
    high[2] += 3.0
    tracker = Tracker(seeded_model(tiny_config), tiny_config)
    result = step_with_network_box(tracker, toy_dataset, tracklet, high, monkeypatch)
    assert result.box[2] == pytest.approx(high[2])


def test_a_tracking_step_holds_the_box_down(toy_dataset, tiny_config, monkeypatch):
    """A network box 0.4 m above the previous one is reported 0.01 m above it, and fed back."""
    tracklet = toy_dataset.tracklets[0]
    tracker = Tracker(seeded_model(tiny_config), _climbing(tiny_config, 0.01))
    high = tracklet.boxes[0].copy()
    high[2] += 0.4
    result = step_with_network_box(tracker, toy_dataset, tracklet, high, monkeypatch)
    assert result.box[2] == pytest.approx(tracklet.boxes[0][2] + 0.01)
    np.testing.assert_array_equal(tracker.state.previous_box, result.box)


def test_a_zero_limit_keeps_the_first_height_and_lockstep_agrees(toy_dataset, tiny_config):
    model = seeded_model(tiny_config)
    cfg = _climbing(tiny_config, 0.0)
    tracklets = toy_dataset.tracklets
    flat = track_sequential(lambda: Tracker(model, cfg), cfg, toy_dataset, tracklets, False)
    for run in flat.runs:
        heights = np.stack(run.boxes)[:, 2]
        np.testing.assert_array_equal(heights, run.tracklet.boxes[0][2])
    batched = track_lockstep(model, cfg, toy_dataset, tracklets, batch_size=2, progress=False)
    assert_same_boxes(flat.runs, batched.runs)


def test_a_longer_gap_between_timed_scans_allows_more_climb(toy_dataset, tiny_config, monkeypatch):
    tracklet = toy_dataset.tracklets[0]
    tracker = Tracker(seeded_model(tiny_config), _climbing(tiny_config, 0.01))
    high = tracklet.boxes[0].copy()
    high[2] += 0.4
    result = step_with_network_box(tracker, toy_dataset, tracklet, high, monkeypatch, 0.4)
    assert result.box[2] == pytest.approx(tracklet.boxes[0][2] + 0.04)  # 4 frames' worth


def test_registration_beside_the_network_takes_the_bounded_height(
    toy_dataset, tiny_config, monkeypatch
):
    """The final box is committed to both: registration's last box, motion and object points
    are those of the bounded box, on a frame the network answered and on one registration
    answered (its box raised by the network's score below the threshold)."""
    tracklet = toy_dataset.tracklets[0]
    for below_score in (0.5, 0.95):  # the network (score 0.9) answers, then registration
        cfg = _climbing(
            tiny_config,
            0.01,
            0.0,
            "tracker.registration.enabled=true",
            f"tracker.registration.below_score={below_score}",
        )
        tracker = Tracker(seeded_model(tiny_config), cfg)
        high = tracklet.boxes[0].copy()
        high[2] += 0.4
        result = step_with_network_box(tracker, toy_dataset, tracklet, high, monkeypatch)
        assert result.source == ("network" if below_score < 0.9 else "registration")
        registration = tracker.state.stage("registration").registration
        np.testing.assert_allclose(registration.box, result.box, atol=1e-12)
        climb = result.box[2] - tracklet.boxes[0][2]
        assert abs(climb) <= 0.01 + 1e-12
        assert registration.velocity[2] == pytest.approx(climb)  # its motion: bounded
