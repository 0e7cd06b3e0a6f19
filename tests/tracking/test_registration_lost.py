"""A registration step that cannot register (design §3.6, ``tracker.registration.lost_motion``):
the settings that build the stage's registration tracker, and where a lost step leaves the
object: still in the world, moved on by its own motion there, or carried on."""

import numpy as np
import pytest

from mcstn.tracking import Tracker
from mcstn.tracking.registration_tracker import RegistrationTracker

from .runs import after_a_turning_step, registration_beside, seeded_model


def test_the_registration_settings_reach_the_stages_tracker(toy_dataset, tiny_config):
    """``tracker.registration.min_points`` and ``lost_motion`` build the stage's registration
    tracker; registration alone keeps the tracker's defaults; bad values are refused."""
    from mcstn.config.tracker import RegistrationConfig
    from mcstn.errors import ConfigError

    model = seeded_model(tiny_config)
    tracklet = toy_dataset.tracklets[0]
    for extra, min_points, keeps_still in (
        ((), 8, False),
        (("tracker.registration.min_points=5", "tracker.registration.lost_motion=still"), 5, True),
    ):
        tracker = Tracker(model, registration_beside(tiny_config, 2.0, 0.0, *extra))
        tracker.init(toy_dataset.load_points(tracklet, 0), tracklet.boxes[0])
        registration = tracker.state.stage("registration").registration
        assert (registration.min_points, registration.lost_keeps_still) == (min_points, keeps_still)
    for bad, name in (
        (dict(min_points=2), "min_points"),
        (dict(lost_motion="stop"), "lost_motion"),
    ):
        with pytest.raises(ConfigError, match=name):
            RegistrationConfig(**bad).validate()


def test_a_lost_step_keeps_the_object_still_in_the_world_where_the_motion_is_known():
    """``lost_motion`` still: a low-score frame registration cannot register (an empty scan)
    keeps the last box carried by the sensor's motion (a sensor that drove 1 m and turned
    0.1 rad); with no pose the last box as given; with carry the constant-velocity guess."""
    from dataclasses import replace as replace_field
    from types import SimpleNamespace

    from mcstn.config.tracker import RegistrationConfig
    from mcstn.geometry import carry_box, points_from_box_frame
    from mcstn.tracking.stages.base import NETWORK, Candidate
    from mcstn.tracking.stages.registration_beside import RegistrationBesideStage

    rng = np.random.default_rng(0)
    last = np.array([40.0, 2.0, -0.9, 1.8, 4.2, 1.5, 0.3])
    local = rng.uniform(-0.5, 0.5, (300, 3)) * last[[4, 3, 5]] * 0.9
    scan = points_from_box_frame(local, last).astype(np.float32)
    context, motion = after_a_turning_step(last)
    candidate = Candidate(last + 1.0, 0.1, NETWORK, False, 0, True)
    for lost_motion, given, expected in (
        ("still", context, carry_box(last, motion)),
        ("still", replace_field(context, ego_motion=None), last),
        ("carry", context, last + np.array([0.5, 0, 0, 0, 0, 0, 0])),  # its last motion
    ):
        settings = RegistrationConfig(enabled=True, below_score=0.4, lost_motion=lost_motion)
        registration = RegistrationTracker(lost_keeps_still=lost_motion == "still")
        registration.init(scan, last - np.array([0.5, 0, 0, 0, 0, 0, 0]), seed=0)
        registration.follow(last, scan)  # it moved 0.5 m along x in the last frame
        stage = RegistrationBesideStage(registration, settings, compares=False)
        answer = stage.adjust(candidate, given)
        assert answer.source_lost
        np.testing.assert_allclose(answer.box, expected, atol=1e-9)
    assert RegistrationBesideStage.reads_poses(
        SimpleNamespace(registration=RegistrationConfig(lost_motion="still_sparse"))
    )
    assert not RegistrationBesideStage.reads_poses(SimpleNamespace(registration=settings))


def test_a_lost_step_moves_on_by_the_objects_motion_in_the_world():
    """``lost_motion`` world: the last box carried by the sensor's motion, moved on by the
    object's motion in the world (``StepContext.world_velocity``, m a frame) times the frames
    elapsed where that is at least ``lost_still_speed``; below it, still in the world."""
    from dataclasses import replace as replace_field
    from types import SimpleNamespace

    from mcstn.config.tracker import RegistrationConfig
    from mcstn.data.poses import planar_poses
    from mcstn.geometry import carry_box
    from mcstn.tracking.stages.registration_beside import RegistrationBesideStage

    last = np.array([40.0, 2.0, -0.9, 1.8, 4.2, 1.5, 0.3])
    before_pose, now_pose = planar_poses(np.array([[0.0, 0, 0, 0], [1.0, 0, 0, 0.1]]))
    motion = np.linalg.inv(now_pose) @ before_pose
    context = SimpleNamespace(ego_motion=motion, world_velocity=np.array([0.3, -0.4]), elapsed=2.0)
    settings = RegistrationConfig(lost_motion="world", lost_still_speed=0.2)
    stage = SimpleNamespace(settings=settings)
    lost_box = RegistrationBesideStage._lost_box
    expected = carry_box(last, motion)
    expected[:2] += [0.6, -0.8]
    np.testing.assert_allclose(lost_box(stage, last, context), expected, atol=1e-9)
    slow = replace_field(settings, lost_still_speed=0.6)  # 0.5 m a frame: still
    np.testing.assert_allclose(
        lost_box(SimpleNamespace(settings=slow), last, context), carry_box(last, motion)
    )
    assert lost_box(stage, last, SimpleNamespace(ego_motion=None, world_velocity=None)) is None
    assert RegistrationBesideStage.reads_poses(SimpleNamespace(registration=settings))
