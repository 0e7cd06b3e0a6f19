"""The hold for objects still in the world (design §3.11): where an object stands from the
scans' poses, the stage that puts a stray box back there, and the pipeline around it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mcstn.data.poses import planar_poses
from mcstn.errors import ConfigError, TrackerInputError
from mcstn.tracking import Tracker
from mcstn.tracking.lockstep import track_lockstep
from mcstn.tracking.motion import still_centre
from mcstn.tracking.stages.base import NETWORK, Candidate, StepContext
from mcstn.tracking.stages.hold import HoldStage
from mcstn.tracking.state import TrackState, check_pose

from .runs import answering, configured, seeded_model

PARKED = np.array([12.0, 2.0, -0.9])  # metres, the first scan's sensor frame (the world)
SIZE = np.array([1.7, 4.0, 1.5])


def driving_poses(frames: int, speed: float = 1.0, turn: float = 0.02) -> np.ndarray:
    """(T, 4, 4) a sensor driving ``speed`` m a frame along a slow left curve."""
    yaw = turn * np.arange(frames)
    x = np.cumsum(np.r_[0.0, speed * np.cos(yaw[:-1])])
    y = np.cumsum(np.r_[0.0, speed * np.sin(yaw[:-1])])
    return planar_poses(np.column_stack([x, y, np.zeros(frames), yaw]))


def seen_from(pose: np.ndarray, world_xyz: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """The box (7,) of a world point (first scan's frame) as the sensor at ``pose`` sees it."""
    inv = np.linalg.inv(pose)
    centre = inv[:3, :3] @ world_xyz + inv[:3, 3]
    heading = np.arctan2(inv[1, 0], inv[0, 0]) + yaw
    return np.concatenate([centre, SIZE, [heading]])


def state_with(boxes, poses) -> TrackState:
    boxes = [np.asarray(b, dtype=np.float64) for b in boxes]
    return TrackState(
        first_box=boxes[0],
        first_template=np.zeros((0, 3)),
        previous_box=boxes[-1],
        previous_template=np.zeros((0, 3)),
        rng=np.random.default_rng(0),
        box_points=0,
        history=boxes,
        timestamps=[None] * len(boxes),
        poses=list(poses),
    )


def test_a_parked_car_behind_a_driving_sensor_stands_where_the_poses_carry_it():
    poses = driving_poses(9)
    boxes = [seen_from(poses[t], PARKED) for t in range(8)]  # a metre a frame in the sensor frame
    state = state_with(boxes, poses[:8])
    centre = still_centre(state, poses[8], window=10, min_boxes=5, still_m=0.4)
    np.testing.assert_allclose(centre, seen_from(poses[8], PARKED)[:2], atol=1e-9)
    # too few boxes with a pose, no current pose, or a car that moves in the world: none
    assert still_centre(state, poses[8], window=4, min_boxes=5, still_m=0.4) is None
    assert still_centre(state, None, window=10, min_boxes=5, still_m=0.4) is None
    unknown = state_with(boxes, [None] * 4 + list(poses[4:8]))
    assert still_centre(unknown, poses[8], window=10, min_boxes=5, still_m=0.4) is None
    moving = [seen_from(poses[t], PARKED + [0.1 * t, 0, 0]) for t in range(8)]  # 0.7 m in all
    state = state_with(moving, poses[:8])
    assert still_centre(state, poses[8], window=10, min_boxes=5, still_m=0.4) is None
    assert still_centre(state, poses[8], window=10, min_boxes=5, still_m=0.8) is not None


def test_the_median_ignores_one_stray_box():
    poses = driving_poses(7)
    boxes = [seen_from(poses[t], PARKED + [0.0, 0.3 * (t == 3), 0.0]) for t in range(6)]
    centre = still_centre(state_with(boxes, poses[:6]), poses[6], 10, 5, 0.4)
    np.testing.assert_allclose(centre, seen_from(poses[6], PARKED)[:2], atol=1e-9)


def test_the_first_box_places_a_still_car_however_long_ago_it_was_given():
    """``first_box``: the given box, not the network's noisy ones, says where a still car
    stands, also once it has left the window (it joins the window's boxes in the stillness
    test); a car whose last boxes left it by ``still_m`` or more is not still."""
    poses = driving_poses(10)
    noise = [0.0, 0.15, 0.15, 0.15, -0.1, 0.15, 0.15, 0.15, 0.15]  # metres along x
    boxes = [seen_from(poses[t], PARKED + [noise[t], 0.0, 0.0]) for t in range(9)]
    state = state_with(boxes, poses[:9])
    first = still_centre(state, poses[9], 10, 5, 0.4, first_box=True)
    np.testing.assert_allclose(first, seen_from(poses[9], PARKED)[:2], atol=1e-9)
    median = still_centre(state, poses[9], 10, 5, 0.4)
    np.testing.assert_allclose(median, seen_from(poses[9], PARKED + [0.15, 0, 0])[:2], atol=1e-9)
    # the first box is 8 boxes before the last 6: still the answer
    np.testing.assert_allclose(still_centre(state, poses[9], 6, 5, 0.4, first_box=True), first)
    drifted = [seen_from(poses[t], PARKED + [0.5 * (t > 2), 0, 0]) for t in range(9)]
    drifted_state = state_with(drifted, poses[:9])
    assert still_centre(drifted_state, poses[9], 6, 5, 0.4) is not None  # still since frame 3
    assert still_centre(drifted_state, poses[9], 6, 5, 0.4, first_box=True) is None
    moving = [seen_from(poses[t], PARKED + [0.1 * t, 0, 0]) for t in range(9)]
    assert still_centre(state_with(moving, poses[:9]), poses[9], 10, 5, 0.4, True) is None
    unposed = state_with(boxes, [None] + list(poses[1:9]))  # the first scan's pose unknown
    np.testing.assert_allclose(still_centre(unposed, poses[9], 10, 5, 0.4, True), median)


def test_a_still_car_is_turned_as_its_first_box_carried_by_the_poses():
    """``still_heading``: the given box's yaw carried into the current scan (the sensor turned
    0.02 rad a frame); with ``yaw_rad`` the stage turns a still car's box back to it."""
    from mcstn.tracking.motion import still_heading

    poses = driving_poses(6)
    boxes = [seen_from(poses[t], PARKED, yaw=0.3) for t in range(5)]
    state = state_with(boxes, poses[:5])
    np.testing.assert_allclose(still_heading(state, poses[5]), seen_from(poses[5], PARKED, 0.3)[6])
    assert still_heading(state, None) is None
    assert still_heading(state_with(boxes, [None, *poses[1:5]]), poses[5]) is None
    box = np.array([5.0, 1.0, -0.9, 1.7, 4.0, 1.5, 0.5])
    candidate = Candidate(box, 0.8, NETWORK, False, 100, False)
    turned = replace(context_at([5.0, 1.0]), still_yaw=0.3)
    held = HoldStage(hold_m=0.2, yaw_rad=0.1).adjust(candidate, turned)
    np.testing.assert_allclose(held.box, [5.0, 1.0, -0.9, 1.7, 4.0, 1.5, 0.3])
    assert HoldStage(hold_m=0.2).adjust(candidate, turned) is candidate  # yaw_rad 0: off
    assert HoldStage(hold_m=0.2, yaw_rad=0.3).adjust(candidate, turned) is candidate


def test_the_hold_centre_is_median_or_first():
    from mcstn.config.tracker import HoldConfig

    HoldConfig(centre="first", yaw_rad=0.1).validate()
    with pytest.raises(ConfigError, match="hold.centre"):
        HoldConfig(centre="mean").validate()
    with pytest.raises(ConfigError, match="hold.yaw_rad"):
        HoldConfig(yaw_rad=-0.1).validate()
    # the yaw is held to the first box: with the median it would be silently ignored
    HoldConfig(centre="median", yaw_rad=0.0).validate()
    with pytest.raises(ConfigError, match="needs hold.centre first"):
        HoldConfig(centre="median", yaw_rad=0.05).validate()


def context_at(still) -> StepContext:
    return StepContext(
        points=np.zeros((0, 3), np.float32),
        window=None,
        timestamp=None,
        elapsed=1.0,
        velocity=np.zeros(4),
        previous_box=np.zeros(7),
        expected_centre=np.zeros(2),
        still_centre=None if still is None else np.asarray(still, dtype=np.float64),
    )


def test_the_stage_puts_a_far_box_back_and_leaves_a_near_one():
    stage = HoldStage(hold_m=0.2)
    box = np.array([5.0, 1.0, -0.9, 1.7, 4.0, 1.5, 0.3])
    candidate = Candidate(box, 0.8, NETWORK, False, 100, False)
    held = stage.adjust(candidate, context_at([5.5, 1.0]))
    np.testing.assert_allclose(held.box, [5.5, 1.0, -0.9, 1.7, 4.0, 1.5, 0.3])  # x, y only
    assert held.score == candidate.score and held.source == NETWORK
    assert stage.adjust(candidate, context_at([5.15, 1.0])) is candidate
    assert stage.adjust(candidate, context_at(None)) is candidate


def hold_tracker(tiny_config, *extra) -> Tracker:
    cfg = configured(tiny_config, "tracker.hold.enabled=true", *extra)
    return Tracker(seeded_model(cfg), cfg)


def scan_of(box: np.ndarray) -> np.ndarray:
    rng = np.random.default_rng(0)
    local = rng.uniform(-0.5, 0.5, (300, 3)) * box[[4, 3, 5]]
    c, s = np.cos(box[6]), np.sin(box[6])
    xyz = local @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) + box[:3]
    return xyz.astype(np.float32)


def test_a_passer_taking_the_network_s_peak_is_held_off(tiny_config, monkeypatch):
    poses = driving_poses(8)
    truth = [seen_from(poses[t], PARKED) for t in range(8)]
    for given_poses, expect_held in ((poses, True), ([None] * 8, False)):
        tracker = hold_tracker(tiny_config)
        tracker.init(scan_of(truth[0]), truth[0], seed=0, pose=given_poses[0])
        for t in range(1, 7):  # the network follows the parked car
            answering(monkeypatch, truth[t])
            result = tracker.track(scan_of(truth[t]), pose=given_poses[t])
            np.testing.assert_allclose(result.box[:2], truth[t][:2], atol=1e-6)
        passer = truth[7].copy()
        passer[1] += 1.5  # a car passing in the next lane takes the peak
        answering(monkeypatch, passer)
        result = tracker.track(scan_of(truth[7]), pose=given_poses[7])
        expected = truth[7] if expect_held else passer
        np.testing.assert_allclose(result.box[:2], expected[:2], atol=1e-6)


def test_with_centre_first_a_parked_car_is_held_at_its_given_box(tiny_config, monkeypatch):
    """The network answers a parked car 0.3 m off its place, the same every frame: the median
    of its boxes keeps that bias, the first (given) box carried by the poses does not."""
    poses = driving_poses(9)
    truth = [seen_from(poses[t], PARKED) for t in range(9)]
    biased = [seen_from(poses[t], PARKED + [0.3, 0.0, 0.0]) for t in range(9)]
    ends = {}
    for centre in ("median", "first"):
        tracker = hold_tracker(tiny_config, f"tracker.hold.centre={centre}")
        tracker.init(scan_of(truth[0]), truth[0], seed=0, pose=poses[0])
        for t in range(1, 9):
            answering(monkeypatch, biased[t])
            ends[centre] = tracker.track(scan_of(truth[t]), pose=poses[t]).box
    np.testing.assert_allclose(ends["first"][:2], truth[8][:2], atol=1e-6)
    assert np.hypot(*(ends["median"][:2] - truth[8][:2])) > 0.25


def test_a_car_that_drives_is_never_held(tiny_config, monkeypatch):
    poses = driving_poses(8)
    truth = [seen_from(poses[t], PARKED + [0.8 * t, 0.0, 0.0]) for t in range(8)]
    tracker = hold_tracker(tiny_config)
    tracker.init(scan_of(truth[0]), truth[0], seed=0, pose=poses[0])
    for t in range(1, 8):
        answering(monkeypatch, truth[t])
        result = tracker.track(scan_of(truth[t]), pose=poses[t])
        np.testing.assert_allclose(result.box[:2], truth[t][:2], atol=1e-6)


class PosedToy:
    """The tracking tests' toy world with a pose per scan, counting the poses asked for."""

    def __init__(self, toy) -> None:
        self.toy, self.tracklets, self.asked = toy, toy.tracklets, 0

    def load_points(self, tracklet, index):
        return self.toy.load_points(tracklet, index)

    def scan_pose(self, tracklet, index):
        self.asked += 1
        return np.eye(4)


def test_poses_are_looked_for_only_where_a_stage_reads_them(tiny_config, toy_dataset):
    for extra, asks in (((), False), (("tracker.hold.enabled=true",), True)):
        cfg = configured(tiny_config, *extra)
        world = PosedToy(toy_dataset)
        outcome = track_lockstep(seeded_model(cfg), cfg, world, world.tracklets, progress=False)
        assert len(outcome.runs) == len(world.tracklets)
        assert (world.asked > 0) == asks


def test_bad_poses_and_settings_are_refused(tiny_config):
    with pytest.raises(TrackerInputError, match="shape"):
        check_pose(np.eye(3))
    with pytest.raises(TrackerInputError, match="non-finite"):
        check_pose(np.full((4, 4), np.nan))
    with pytest.raises(TrackerInputError, match="rotation"):
        check_pose(np.diag([2.0, 1.0, 1.0, 1.0]))
    np.testing.assert_allclose(check_pose(np.eye(4)[:3]), np.eye(4))
    with pytest.raises(ConfigError, match="min_boxes"):
        configured(tiny_config, "tracker.hold.min_boxes=12")


def test_a_car_driving_off_from_rest_is_let_go_after_max_held_frames(tiny_config, monkeypatch):
    poses = driving_poses(14)
    world = [PARKED + [max(0, t - 7) * 1.0, 0.0, 0.0] for t in range(14)]  # 1 m off at frame 8
    truth = [seen_from(poses[t], world[t]) for t in range(14)]
    for max_held in (0, 3):
        tracker = hold_tracker(tiny_config, f"tracker.hold.max_held={max_held}")
        tracker.init(scan_of(truth[0]), truth[0], seed=0, pose=poses[0])
        for t in range(1, 14):
            answering(monkeypatch, truth[t])
            box = tracker.track(scan_of(truth[t]), pose=poses[t]).box
            # held from frame 8 on: for ever without max_held, else for max_held frames
            held = t >= 8 and (max_held == 0 or t < 8 + max_held)
            expected = seen_from(poses[t], PARKED) if held else truth[t]
            np.testing.assert_allclose(box[:2], expected[:2], atol=1e-6)


def test_the_world_prediction_follows_the_object_not_the_turning_sensor():
    """``jump_prediction.frame: world``: the last two boxes carried by the poses predict a car
    driving straight exactly while the sensor turns; in the sensor frame they do not."""
    from mcstn.tracking.motion import predicted_centre, velocity_per_frame, world_prediction

    poses = driving_poses(4, speed=1.0, turn=0.15)
    world = [PARKED + [0.8 * t, 0.3 * t, 0.0] for t in range(4)]
    boxes = [seen_from(poses[t], world[t]) for t in range(3)]
    state = state_with(boxes, poses[:3])
    truth = seen_from(poses[3], world[3])[:2]
    np.testing.assert_allclose(world_prediction(state, poses[3], 1.0, 0.1), truth, atol=1e-9)
    in_sensor = predicted_centre(boxes[-1], velocity_per_frame(state, 0.1), 1.0)
    assert np.hypot(*(in_sensor - truth)) > 0.2  # the sensor's turn moves it
    assert world_prediction(state, None, 1.0, 0.1) is None
    unknown = state_with(boxes, [poses[0], None, poses[2]])
    assert world_prediction(unknown, poses[3], 1.0, 0.1) is None


def test_with_empty_below_a_car_that_left_its_place_is_let_go(tiny_config, monkeypatch):
    """``empty_below``: held while points still stand where the car stood (it overlaps its
    place), not once that place is empty (a 4 m car 4 m on)."""
    poses = driving_poses(14)
    world = [PARKED + [max(0, t - 7) * 1.0, 0.0, 0.0] for t in range(14)]  # 1 m off at frame 8
    truth = [seen_from(poses[t], world[t]) for t in range(14)]
    tracker = hold_tracker(tiny_config, "tracker.hold.empty_below=3")
    tracker.init(scan_of(truth[0]), truth[0], seed=0, pose=poses[0])
    for t in range(1, 14):
        answering(monkeypatch, truth[t])
        box = tracker.track(scan_of(truth[t]), pose=poses[t]).box
        held = 8 <= t <= 10  # 1, 2, 3 m on: the car still overlaps its place
        expected = seen_from(poses[t], PARKED) if held else truth[t]
        np.testing.assert_allclose(box[:2], expected[:2], atol=1e-6)


def test_the_world_velocity_is_the_objects_own_motion_not_the_sensors():
    """A parked car behind a sensor driving a metre a frame: about none; a car that follows
    the sensor (still in its frame): the sensor's speed; one driving 0.5 m a frame across
    the world: that, in the current scan's axes. None without poses."""
    from mcstn.tracking.motion import world_velocity

    poses = driving_poses(11, turn=0.0)
    parked = [seen_from(poses[t], PARKED) for t in range(10)]
    np.testing.assert_allclose(
        world_velocity(state_with(parked, poses[:10]), poses[10], 10), 0.0, atol=1e-9
    )
    follower = [np.concatenate([[-20.0, 0.0, -0.9], SIZE, [0.0]]) for _ in range(10)]
    np.testing.assert_allclose(
        world_velocity(state_with(follower, poses[:10]), poses[10], 10), [1.0, 0.0], atol=1e-9
    )
    crossing = [seen_from(poses[t], PARKED + [0.0, 0.5 * t, 0.0]) for t in range(10)]
    np.testing.assert_allclose(
        world_velocity(state_with(crossing, poses[:10]), poses[10], 4), [0.0, 0.5], atol=1e-9
    )
    assert world_velocity(state_with(parked, poses[:10]), None, 10) is None
    assert world_velocity(state_with(parked[:1], poses[:1]), poses[1], 10) is None
