import importlib.util

import numpy as np
import pytest

from mcstn.geometry import normalize_angle, points_from_box_frame, rotation_z
from mcstn.tracking import PreviousBoxTracker, registration
from mcstn.tracking.baselines import RegistrationTracker, baseline_trackers
from mcstn.tracking.registration import (
    KD_TREES,
    nearest_neighbours,
    neighbour_search,
    register_points,
    voxel_thin,
)

SIZE = np.array([1.8, 4.4, 1.5])  # w, l, h
SEARCHES = ("brute", *KD_TREES)


@pytest.fixture(params=SEARCHES)
def search_name(request, monkeypatch):
    """Each nearest-neighbour search in turn (a library's is skipped when not installed)."""
    name = request.param
    if name != "brute" and importlib.util.find_spec(name) is None:
        pytest.skip(f"{name} is not installed")
    monkeypatch.setattr(registration, "NEIGHBOUR_SEARCH", name)
    return name


def car_points(rng, n=1500):
    """Object-frame points of a car-like shape: a lower body box and a shorter cabin on top
    (x forward, z up, origin at the box centre; bottom 0.75 m below)."""
    body = rng.uniform(-0.5, 0.5, (n, 3)) * np.array([4.4, 1.8, 0.8])
    face = rng.integers(0, 3, n)
    extent = np.array([4.4, 1.8, 0.8])
    body[np.arange(n), face] = np.sign(body[np.arange(n), face]) * extent[face] / 2
    body[:, 2] -= 0.35
    cabin = rng.uniform(-0.5, 0.5, (n // 2, 3)) * np.array([2.2, 1.6, 0.7])
    cabin[:, 1] = np.sign(cabin[:, 1]) * 0.8
    cabin[:, 0] -= 0.4
    cabin[:, 2] += 0.4
    return np.concatenate([body, cabin])


def scene(rng, box, local, outliers=300):
    """A scan: the object's points at ``box``, a ground plane at its bottom, clutter around
    it (uniform points in the search region, at least 0.3 m away from the box)."""
    obj = points_from_box_frame(local, box)
    ground = np.column_stack(
        [
            rng.uniform(box[0] - 8, box[0] + 8, 6000),
            rng.uniform(box[1] - 8, box[1] + 8, 6000),
            rng.normal(box[2] - SIZE[2] / 2, 0.02, 6000),
        ]
    )
    near = rng.uniform(-1, 1, (outliers, 3)) * np.array([SIZE[1] / 2 + 1, SIZE[0] / 2 + 1, 0.7])
    outside = (np.abs(near[:, :2]) > np.array([SIZE[1] / 2, SIZE[0] / 2]) + 0.3).any(axis=1)
    clutter = points_from_box_frame(near[outside], box)
    return np.concatenate([obj, ground, clutter]).astype(np.float32)


def test_nearest_neighbours_match_a_reference_and_voxel_thin_keeps_one_per_cell(rng):
    queries, targets = rng.normal(size=(50, 3)), rng.normal(size=(300, 3))
    index, distance = nearest_neighbours(queries, targets)
    reference = np.linalg.norm(queries[:, None] - targets[None], axis=2)
    assert np.array_equal(index, reference.argmin(1))
    assert np.allclose(distance, reference.min(1))
    points = rng.uniform(0, 1, (2000, 3))
    thin = voxel_thin(points, 0.25)
    cells = np.floor(thin / 0.25).astype(int)
    assert len(thin) == len(np.unique(cells, axis=0)) == 64


def test_voxel_thin_keeps_the_first_point_of_each_cell_in_order(rng):
    """The same points, in the same order, as the row-wise np.unique it replaces."""
    for scale, voxel in ((0.3, 0.05), (80.0, 0.1), (5.0, 1.0)):
        points = rng.normal(scale=scale, size=(3000, 3))
        shuffle = np.random.default_rng(7)
        order = np.random.default_rng(7).permutation(len(points))
        cells = np.floor(points[order] / voxel).astype(np.int64)
        _, first = np.unique(cells, axis=0, return_index=True)
        assert np.array_equal(voxel_thin(points, voxel, shuffle), points[order[np.sort(first)]])
        _, first = np.unique(np.floor(points / voxel), axis=0, return_index=True)
        assert np.array_equal(voxel_thin(points, voxel), points[np.sort(first)])


def test_every_search_keeps_the_brute_force_matches(rng, search_name):
    targets = rng.uniform(-3, 3, (2000, 3))
    brute, search = neighbour_search(targets, "brute"), neighbour_search(targets)
    for gate in (0.05, 0.2, 1.0):
        moved = rng.uniform(-2, 2, (200, 3))
        want, got = brute.nearest(moved, gate, 5), search.nearest(moved, gate, 5)
        keep = want[1] <= gate
        assert 0 < keep.sum() < len(moved) or gate == 1.0
        assert np.array_equal(got[1] <= gate, keep)
        assert np.array_equal(got[0][keep], want[0][keep])
        assert np.array_equal(got[1][keep], want[1][keep])
    # none kept, the gated box of the moved points holds 3 targets: with 3 needed both search
    # on (the ICP then stops for too few matches), with 4 needed both stop at once
    line = np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0], [9.0, 0.0, 0.0]])
    moved = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]])
    for name in ("brute", search_name):
        found = neighbour_search(line, name).nearest(moved, 0.2, 3)
        assert found is not None and not np.any(found[1] <= 0.2)
        assert neighbour_search(line, name).nearest(moved, 0.2, 4) is None
        # ten points kept, all on one target: the box holds 1 target, too few for 3 matches
        crowd = np.random.default_rng(1).uniform(-0.05, 0.05, (10, 3))
        assert neighbour_search(line - line[0], name).nearest(crowd, 0.2, 3) is None


def test_icp_recovers_a_known_rigid_motion_despite_ground_and_outliers(rng, search_name):
    local = car_points(rng)
    source = local[local[:, 2] > -0.5]  # the ground cut the tracker makes
    true_pose = np.array([12.0, -3.0, -0.9, 0.6])
    box = np.array([*true_pose[:3], *SIZE, true_pose[3]])
    scan = scene(rng, box, local)
    target = scan[scan[:, 2] > box[2] - SIZE[2] / 2 + 0.25]
    start = true_pose + np.array([0.4, -0.3, 0.1, np.radians(6)])
    result = register_points(source, target, start)
    assert result.converged
    assert np.allclose(result.pose[:3], true_pose[:3], atol=0.01)
    assert abs(normalize_angle(result.pose[3] - true_pose[3])) < np.radians(0.5)


def moving_car(rng, frames=12, resample=False):
    """Scans of a car turning and speeding up, and its true boxes."""
    local = car_points(rng)
    boxes, scans = [], []
    box = np.array([10.0, 2.0, -0.9, *SIZE, 0.2])
    for k in range(frames):
        boxes.append(box.copy())
        scans.append(scene(rng, box, car_points(rng) if resample else local))
        box = box.copy()
        heading = box[6]
        speed = 0.5 + 0.05 * k
        box[:2] += speed * np.array([np.cos(heading), np.sin(heading)])
        box[6] += np.radians(2.0)
    return np.array(boxes), scans


@pytest.mark.parametrize("resample", [False, True])
def test_registration_tracker_follows_a_moving_car(rng, resample, search_name):
    boxes, scans = moving_car(rng, resample=resample)
    tracker = RegistrationTracker()
    tracker.init(scans[0], boxes[0], seed=0)
    tolerance = 0.08 if resample else 0.01  # re-sampled surfaces: a few cm
    yaw_tolerance = np.radians(2.0 if resample else 0.5)
    for scan, truth in zip(scans[1:], boxes[1:]):
        result = tracker.track(scan)
        assert not result.lost
        assert np.hypot(*(result.box[:2] - truth[:2])) < tolerance
        assert abs(result.box[2] - truth[2]) < tolerance
        assert abs(normalize_angle(result.box[6] - truth[6])) < yaw_tolerance
        assert np.array_equal(result.box[3:6], boxes[0][3:6])


def test_object_points_leave_the_ground_out(rng):
    boxes, scans = moving_car(rng, frames=2)
    tracker = RegistrationTracker(ground_clearance=0.25)
    tracker.init(scans[0], boxes[0], seed=0)
    assert len(tracker.template) > 50
    assert tracker.template[:, 2].min() > -SIZE[2] / 2 + 0.25  # box frame: bottom at -h/2
    kept_ground = RegistrationTracker(ground_clearance=0.0)
    kept_ground.init(scans[0], boxes[0], seed=0)
    assert kept_ground.template[:, 2].min() < -SIZE[2] / 2 + 0.05


def test_same_scan_keeps_the_box_and_a_displaced_start_returns(rng):
    local = car_points(rng)
    box = np.array([15.0, 4.0, -0.8, *SIZE, -1.0])
    scan = scene(rng, box, local)
    tracker = RegistrationTracker()
    tracker.init(scan, box, seed=1)
    same = tracker.track(scan).box  # thinned differently: the clouds differ by millimetres
    assert np.hypot(*(same[:2] - box[:2])) < 0.005 and abs(same[2] - box[2]) < 0.005
    assert abs(normalize_angle(same[6] - box[6])) < np.radians(0.1)
    tracker = RegistrationTracker()
    tracker.init(scan, box, seed=1)
    tracker.restart_from(box + np.array([0.5, -0.4, 0.05, 0, 0, 0, np.radians(5)]))
    back = tracker.track(scan).box
    assert np.hypot(*(back[:2] - box[:2])) < 0.01
    assert abs(normalize_angle(back[6] - box[6])) < np.radians(0.5)


def test_empty_scan_keeps_the_constant_velocity_guess_and_flags_it(rng):
    boxes, scans = moving_car(rng, frames=3)
    tracker = RegistrationTracker()
    tracker.init(scans[0], boxes[0], seed=0)
    first = tracker.track(scans[1]).box
    result = tracker.track(np.zeros((0, 3), np.float32))
    assert result.lost
    assert np.allclose(result.box[:2], first[:2] + (first[:2] - boxes[0][:2]))


def test_with_lost_keeps_still_an_empty_scan_keeps_the_last_box(rng):
    boxes, scans = moving_car(rng, frames=3)
    tracker = RegistrationTracker(lost_keeps_still=True)
    tracker.init(scans[0], boxes[0], seed=0)
    first = tracker.track(scans[1]).box
    result = tracker.track(np.zeros((0, 3), np.float32))
    assert result.lost
    assert np.array_equal(result.box, first)  # too few points to tell a motion: it stays
    again = tracker.track(np.zeros((0, 3), np.float32))
    assert np.array_equal(again.box, first)  # and the velocity it leaves is none


def test_min_points_decides_whether_a_sparse_object_is_registered(rng):
    local = car_points(rng)[::300]  # a handful of points, as a car 100 m away shows
    box = np.array([60.0, 4.0, -0.8, *SIZE, 0.0])
    moved = box + np.array([0.3, 0.0, 0, 0, 0, 0, 0])
    first = points_from_box_frame(local, box).astype(np.float32)
    second = points_from_box_frame(local, moved).astype(np.float32)
    count = len(RegistrationTracker(min_points=3, source_voxel=0.01)._object_points(first, box))
    assert 3 <= count < 8
    for min_points, lost in ((8, True), (3, False)):
        tracker = RegistrationTracker(min_points=min_points, source_voxel=0.01, target_voxel=0.01)
        tracker.init(first, box, seed=0)
        result = tracker.track(second)
        assert result.lost is lost
        expected = box if lost else moved  # lost: the guess, which has no motion yet
        assert np.hypot(*(result.box[:2] - expected[:2])) < 0.05


def test_every_baseline_has_the_tracker_interface(rng):
    boxes, scans = moving_car(rng, frames=3)
    assert list(baseline_trackers())[0] == "Previous box"
    for make in baseline_trackers().values():
        tracker = make()
        tracker.init(scans[0], boxes[0], seed=0)
        tracker.restart_from(boxes[0])
        result = tracker.track(scans[1])
        assert result.box.shape == (7,) and np.isfinite(result.box).all()
    assert isinstance(baseline_trackers()["Previous box"](), PreviousBoxTracker)


def test_points_within_counts_the_fit_of_a_pose():
    from mcstn.tracking.registration import points_within

    source = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    yaw = np.pi / 2  # the source turned a quarter and moved to (10, 5, 1)
    target = source @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]]).T + [10.0, 5.0, 1.0]
    assert points_within(source, target, np.array([10.0, 5.0, 1.0, yaw]), 0.01) == 3
    box = np.array([10.0, 5.0, 1.0, 1.0, 1.0, 1.0, yaw])  # a (7,) box is its pose too
    assert points_within(source, target, box, 0.01) == 3
    # shifted 0.5 m along x: only the points that land next to another target point fit
    assert points_within(source, target, np.array([10.5, 5.0, 1.0, yaw]), 0.1) == 0
    assert points_within(source, target, np.array([10.5, 5.0, 1.0, yaw]), 0.6) == 3
    assert points_within(source[:0], target, np.zeros(4), 1.0) == 0


def test_fits_of_poses_are_the_fits_of_each_pose(rng, search_name):
    """One neighbour search for several poses counts what points_within counts pose by pose
    (the poses far apart and far from the origin, the gates wide and narrow)."""
    from mcstn.tracking.registration import fits_of_poses, points_within

    source = car_points(rng)[::4]
    target = source @ rotation_z(0.3).T + [20.0, -7.0, -1.0]
    target = np.concatenate([target, rng.uniform(-30, 30, (500, 3))])
    poses = [np.array([20.0, -7.0, -1.0, 0.3]), np.array([20.4, -6.8, -1.1, 0.25])]
    poses.append(np.array([3.0, 2.0, 0.0, 0.0]))  # nowhere near the object
    for gate in (0.05, 0.2, 0.6):
        want = [points_within(source, target, pose, gate) for pose in poses]
        assert fits_of_poses(source, target, poses, gate) == want
        assert want[0] == len(source) and want[0] > want[2]
        assert want[1] < want[0] or gate > 0.2  # 0.45 m off: only a wide gate forgives it
    assert fits_of_poses(source[:0], target, poses, 0.2) == [0, 0, 0]


def test_compared_step_fits_and_restore_undoes_it(rng):
    """``track_compared`` is ``track`` plus the fit of both boxes; a snapshot restores the
    tracker so that the next step is as if the compared one had not happened (no template
    subsampling here: the generator's draws are the one thing a restore leaves drawn)."""
    boxes, scans = moving_car(rng, frames=3)
    make = lambda: RegistrationTracker(max_source_points=100_000)  # noqa: E731
    plain, compared = make(), make()
    plain.init(scans[0], boxes[0], seed=0)
    compared.init(scans[0], boxes[0], seed=0)
    off = boxes[1] + np.array([0.8, 0.0, 0.0, 0, 0, 0, 0])  # another tracker's poor answer
    saved = compared.snapshot()
    step = compared.track_compared(scans[1], off)
    assert np.array_equal(step.result.box, plain.track(scans[1]).box)
    assert step.own_fit > step.other_fit and step.own_fit >= 0.9 * len(saved.template)
    compared.restore(saved)
    assert np.array_equal(compared.box, boxes[0]) and compared.steps == saved.steps
    again = make()
    again.init(scans[0], boxes[0], seed=0)
    compared.follow(boxes[1], scans[1])
    again.follow(boxes[1], scans[1])
    assert np.array_equal(compared.track(scans[2]).box, again.track(scans[2]).box)


def test_a_scan_window_changes_no_registration_step(rng):
    """Steps given a ScanWindow of their scan (the tracker's, around the last box) equal the
    steps that crop the full scan: track, track_compared and follow alike."""
    from mcstn.geometry.crops import scan_window

    boxes, scans = moving_car(rng, frames=4)
    full, windowed = RegistrationTracker(), RegistrationTracker()
    full.init(scans[0], boxes[0], seed=3)
    windowed.init(scans[0], boxes[0], seed=3)
    for index, (scan, box) in enumerate(zip(scans[1:], boxes[1:])):
        window = scan_window(scan, boxes[index], np.array([8.0, 8.0, 3.0]))
        if index == 0:
            a, b = full.track(scan), windowed.track(scan, window)
            assert np.array_equal(a.box, b.box) and a.search_points == b.search_points
        elif index == 1:
            a = full.track_compared(scan, box)
            b = windowed.track_compared(scan, box, window)
            assert np.array_equal(a.result.box, b.result.box)
            assert (a.own_fit, a.other_fit) == (b.own_fit, b.other_fit)
        else:
            full.follow(box, scan)
            windowed.follow(box, scan, window)
        assert np.array_equal(full.template, windowed.template)
        assert np.array_equal(full.velocity, windowed.velocity)
