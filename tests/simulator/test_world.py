"""Generated worlds: the KITTI reader reads them, labels are KITTI-like, tracklets long."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from mcstn.data.kitti import KittiTracking
from mcstn.data.labels import IMAGE_SIZE, read_labels
from mcstn.data.scans import read_scan
from mcstn.geometry.boxes import normalize_angle
from mcstn.simulator import CLASSES, LidarSensor, WorldSettings, generate_scene, generate_world
from mcstn.simulator.scene import ROAD_BELOW


def _tree_digest(root) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_reader_reads_tree_and_boxes_round_trip(modest_world):
    root, stats = modest_world
    ds = KittiTracking(root, split=[0, 1], category="all")
    assert len(ds.tracklets) == sum(sum(s.tracks.values()) for s in stats)
    for scene_id in (0, 1):
        scene = generate_scene(np.random.default_rng([6, scene_id]), 120, CLASSES)
        for tracklet in (t for t in ds.tracklets if t.scene == scene_id):
            for frame, box in zip(tracklet.frames, tracklet.boxes):
                _, truth = scene.boxes_at(frame)
                k = np.argmin(np.linalg.norm(truth[:, :3] - box[:3], axis=1))
                assert np.allclose(truth[k, :6], box[:6], atol=1e-6)
                assert abs(normalize_angle(truth[k, 6] - box[6])) < 1e-6
    scan = ds.load_points(ds.tracklets[0], 0)
    assert scan.dtype == np.float32 and scan.shape[1] == 4
    assert (root / "calib" / "0000.txt").is_file()
    assert len(list((root / "velodyne" / "0001").glob("*.bin"))) == 120


def test_tracklets_of_every_class_with_kitti_like_lengths(modest_world):
    root, _ = modest_world
    ds = KittiTracking(root, split=[0, 1], category="all")
    lengths = {c: [len(t) for t in ds.tracklets if t.category == c] for c in CLASSES}
    for cls, ls in lengths.items():
        assert ls, f"no {cls} tracklet"
    every = [n for ls in lengths.values() for n in ls]
    assert np.median(every) >= 20
    assert max(every) >= 60
    assert all(n >= 3 for n in every)
    # near objects with plenty of points exist for every class
    for cls in CLASSES:
        best = 0
        for t in (t for t in ds.tracklets if t.category == cls):
            i = int(np.argmin(np.hypot(t.boxes[:, 0], t.boxes[:, 1])))
            from mcstn.geometry.boxes import points_in_box

            best = max(best, int(points_in_box(ds.load_points(t, i), t.boxes[i]).sum()))
        assert best >= 30, (cls, best)


def test_labels_are_kitti_like(modest_world):
    root, _ = modest_world
    labels = read_labels(root / "label_02" / "0000.txt")
    assert labels
    w, h = IMAGE_SIZE
    for lb in labels:
        left, top, right, bottom = lb.bbox
        assert 0 <= left <= right <= w - 1 and 0 <= top <= bottom <= h - 1
        assert 0.0 <= lb.truncated <= 1.0 and lb.occluded in (0, 1, 2)
        assert lb.location[2] > 1.0  # in front of the camera
        assert -np.pi <= lb.alpha <= np.pi
    lines = (root / "label_02" / "0000.txt").read_text().splitlines()
    assert all(len(line.split()) == 17 for line in lines)


def test_same_seed_identical_files_other_seed_differs(tmp_path):
    sensor = LidarSensor(n_azimuth=128)
    digests = []
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        generate_world(tmp_path / name, scenes=1, frames=4, seed=seed, sensor=sensor)
        digests.append(_tree_digest(tmp_path / name))
    assert digests[0] == digests[1]
    assert digests[0] != digests[2]


def test_scan_statistics_full_resolution(tmp_path):
    stats = generate_world(tmp_path, scenes=1, frames=1, seed=1)
    points = read_scan(tmp_path / "velodyne" / "0000" / "000000.bin")
    assert stats[0].points_per_scan == len(points)
    assert 90_000 < len(points) <= 128_000
    rng = np.hypot(points[:, 0], points[:, 1])
    assert rng.max() < 121.0 and rng.min() > 0.9
    assert 0.0 <= points[:, 3].min() and points[:, 3].max() < 1.0
    # ground around the car ~1.73 m below the sensor
    near = (rng > 4) & (rng < 10)
    assert abs(np.median(points[near, 2]) + 1.73) < 0.25


def test_label_boxes_start_within_a_few_centimetres_of_the_rendered_ground():
    """Like KITTI's labels (design §4.11): the road 0-4 cm below the boxes' bottoms, one
    draw per scene."""
    scene = generate_scene(np.random.default_rng([6, 0]), 20, CLASSES)
    gaps = []
    for agent in scene.agents:
        box = agent.boxes[0]
        if np.isfinite(box[0]):
            bottom = box[2] - box[5] / 2
            gaps.append(bottom - float(scene.ground.height(box[:1], box[1:2])[0]))
    gaps = np.array(gaps)
    assert len(gaps) > 5
    lo, hi = ROAD_BELOW
    assert (lo, hi) == (0.0, 0.04)
    assert np.all((gaps >= lo - 1e-6) & (gaps <= hi + 1e-6)) and np.ptp(gaps) < 1e-6


def _parked_footprints(scene) -> list[np.ndarray]:
    """Frame-0 boxes of the parked vehicles (they never move)."""
    return [
        a.boxes[0]
        for a in scene.agents
        if a.kind == "parked" and np.isfinite(a.boxes[0, 0]) and a.cls in ("Car", "Van")
    ]


def _bumper_gaps(boxes: list[np.ndarray]) -> np.ndarray:
    """Per parked vehicle, the gap (m) to its nearest parked neighbour along the row."""
    gaps = []  # nearest other box by centre distance, gap = distance - half lengths
    for i, b in enumerate(boxes):
        best = np.inf
        for j, c in enumerate(boxes):
            if i == j:
                continue
            d = np.hypot(b[0] - c[0], b[1] - c[1]) - (b[4] + c[4]) / 2
            best = min(best, d)
        gaps.append(best)
    return np.array(gaps)


def test_parking_rows_park_bumper_to_bumper_and_spaced_parking_does_not():
    """``parking="rows"``: neighbours 0.4-2.5 m apart (they hide each other's ends), over
    twice as many parked vehicles as spaced parking on the same road; never overlapping."""
    spaced = generate_scene(np.random.default_rng([3, 0]), 5, ("Car", "Van"))
    rows = generate_scene(
        np.random.default_rng([3, 0]), 5, ("Car", "Van"), WorldSettings(parking="rows")
    )
    spaced_boxes, row_boxes = _parked_footprints(spaced), _parked_footprints(rows)
    assert len(row_boxes) > 2 * len(spaced_boxes) > 0
    row_gaps, spaced_gaps = _bumper_gaps(row_boxes), _bumper_gaps(spaced_boxes)
    assert np.median(row_gaps) < 2.5 and row_gaps.min() > 0.2  # no overlap (grown by 0.1 m)
    assert np.median(spaced_gaps) > 4.0


def test_road_below_sets_the_labels_height_above_the_road_and_may_sink_them():
    """``road_below=(lo, hi)``: one draw per scene; a negative ``lo`` puts the road above the
    boxes' bottoms in some scenes (labels drawn into the road)."""
    offsets = []
    for seed in range(12):
        scene = generate_scene(
            np.random.default_rng([seed, 1]), 3, ("Car",), WorldSettings(road_below=(-0.05, 0.1))
        )
        box = next(a.boxes[0] for a in scene.agents if np.isfinite(a.boxes[0, 0]))
        bottom = box[2] - box[5] / 2
        offsets.append(bottom - float(scene.ground.height(box[:1], box[1:2])[0]))
    offsets = np.array(offsets)
    assert np.all((offsets >= -0.05 - 1e-6) & (offsets <= 0.1 + 1e-6))
    assert offsets.min() < 0.0 < offsets.max()


def test_world_settings_refuse_unknown_parking_and_inverted_road_range():
    with pytest.raises(ValueError, match="parking"):
        WorldSettings(parking="valet")
    with pytest.raises(ValueError, match="road_below"):
        WorldSettings(road_below=(0.1, 0.0))


def test_ego_speed_sets_how_far_the_sensor_moves_per_frame():
    """``ego_speed=(0.5, 1.0)`` m/s: the sensor moves at most 10 cm per 10 Hz frame (it may
    stop); the default ego drives at city speed."""
    slow = generate_scene(
        np.random.default_rng([4, 0]), 30, ("Car",), WorldSettings(ego_speed=(0.5, 1.0))
    )
    fast = generate_scene(np.random.default_rng([4, 0]), 30, ("Car",))
    step = {
        name: np.hypot(*np.diff(scene.ego[:, :2], axis=0).T)
        for name, scene in (("slow", slow), ("fast", fast))
    }
    assert step["slow"].max() < 0.1 * 1.15 + 1e-6  # cruise changes up to x1.15
    assert np.median(step["fast"]) > 0.4
    with pytest.raises(ValueError, match="ego_speed"):
        WorldSettings(ego_speed=(0.0, 1.0))


def test_passing_speed_lets_town_traffic_overtake_a_creeping_ego():
    """``passing_speed=8``: the vehicles overtaking a creeping ego (0.5-1 m/s) drive at 8-10
    m/s and reach it; without it they creep at 1.2-1.5 times the ego and hardly come into
    range (they start 90 m behind)."""

    def overtaking_speeds(**knobs) -> np.ndarray:
        settings = WorldSettings(ego_speed=(0.5, 1.0), behind_per_s=2.0, **knobs)
        scene = generate_scene(np.random.default_rng([5, 0]), 60, ("Car",), settings)
        moving = [a.speed[np.isfinite(a.boxes[:, 0])] for a in scene.agents if a.kind == "behind"]
        return np.array([s.max() for s in moving if len(s)])

    creeping, town = overtaking_speeds(), overtaking_speeds(passing_speed=8.0)
    assert len(town) >= 3 > len(creeping)
    assert np.all(creeping < 1.5 * 1.15 * 1.0 + 1e-6)  # cruise changes up to x1.15
    assert np.median(town) > 7.0
    for bad in ({"passing_speed": -1.0}, {"oncoming_per_s": 9.0}, {"behind_per_s": -0.1}):
        with pytest.raises(ValueError, match="passing_speed|per_s"):
            WorldSettings(**bad)
