"""Waymo LiDAR-SOT reader (mcstn.data.waymo_sot) and the per-difficulty table."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mcstn.config.schema import DataConfig
from mcstn.data.calibration import KittiCalibration
from mcstn.data.kitti import KittiTracking
from mcstn.data.labels import label_from_box, write_labels
from mcstn.data.registry import build_dataset
from mcstn.data.tracklets import TrackingDataset
from mcstn.data.waymo_sot import WaymoSOT, resolve_difficulty
from mcstn.errors import DataError, ScanError
from mcstn.geometry.boxes import normalize_angle, points_in_box
from mcstn.simulator.layouts import boxes_to_world, convert_world, ego_trajectory

ORIGIN = (30.0, -20.0, 0.0)  # world origin the Waymo writer uses
# (track id, class, sensor-frame start box, velocity in the sensor frame (m/s), points per frame)
TRACKS = [
    (0, "Car", (8, 2, -0.9, 1.8, 4.2, 1.5, 0.2), (3, 0.5, 0), 80),
    (1, "Car", (-9, 4, -0.9, 1.7, 4.0, 1.4, 2.0), (-1, 0, 0), 40),
    (2, "Van", (14, -5, -0.7, 2.0, 5.0, 2.2, -1.0), (0, 1, 0), 10),
    (3, "Car", (20, 9, -0.9, 1.8, 4.4, 1.5, 3.0), (1, 1, 0), 0),
    (4, "Pedestrian", (5, -3, -0.8, 0.6, 0.8, 1.7, 1.0), (0, 1.2, 0), 25),
    (5, "Pedestrian", (6, 6, -0.8, 0.6, 0.8, 1.7, -2.0), (1, 0, 0), 5),
]
FRAMES = 8


def make_world(root, scenes=(0, 1), seed=0):
    rng = np.random.default_rng(seed)
    calib = KittiCalibration.default()
    for scene in scenes:
        labels = []
        for f in range(FRAMES):
            pts = [rng.uniform([-30, -30, -2], [30, 30, 2], size=(80, 3))]
            for tid, cls, box0, v, n in TRACKS:
                box = np.array(box0, dtype=np.float64)
                box[:3] += np.asarray(v) * 0.1 * f
                box[6] += 0.05 * f
                labels.append(label_from_box(box, calib, f, tid, cls))
                if n:
                    half = 0.45 * box[[4, 3, 5]]
                    local = rng.uniform(-half, half, size=(n, 3))
                    c, s = np.cos(box[6]), np.sin(box[6])
                    pts.append(local @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + box[:3])
            cloud = np.concatenate(pts)
            cloud = np.c_[cloud, np.zeros(len(cloud))].astype(np.float32)
            path = root / "velodyne" / f"{scene:04d}" / f"{f:06d}.bin"
            path.parent.mkdir(parents=True, exist_ok=True)
            cloud.tofile(path)
        write_labels(root / "label_02" / f"{scene:04d}.txt", labels)
        calib.write(root / "calib" / f"{scene:04d}.txt")
    return root


@pytest.fixture(scope="module")
def kitti(tmp_path_factory):
    return KittiTracking(make_world(tmp_path_factory.mktemp("kitti")), split="all", category="all")


@pytest.fixture(scope="module")
def waymo(kitti, tmp_path_factory):
    out = tmp_path_factory.mktemp("waymo")
    convert_world(kitti.root, out, format="waymo-sot")
    return out


def _ref(kitti, t):
    scene = int(t.scene.split("-")[2].split("_")[0])
    (ref,) = [r for r in kitti.tracklets if r.scene == scene and str(r.track_id) == t.track_id]
    return scene, ref


def test_protocol_classes_and_ids(waymo):
    ds = WaymoSOT(waymo, category="all")
    assert isinstance(ds, TrackingDataset) and ds.name == "waymo"
    assert ds.categories == ("vehicle", "pedestrian")
    assert sorted((t.category, t.track_id) for t in ds.tracklets if "0000" in str(t.scene)) == [
        ("pedestrian", "4"),
        ("pedestrian", "5"),
        ("vehicle", "0"),
        ("vehicle", "1"),
        ("vehicle", "2"),
        ("vehicle", "3"),
    ]
    assert all(t.frames == list(range(FRAMES)) for t in ds.tracklets)
    with pytest.raises(DataError, match="unknown Waymo class"):
        WaymoSOT(waymo, category="Car")


def test_round_trip_in_the_vehicle_frame(waymo, kitti):
    ds = WaymoSOT(waymo, category="all")  # points and boxes as stored: each vehicle frame
    for t in ds.tracklets:
        scene, ref = _ref(kitti, t)
        assert np.allclose(t.boxes[:, :6], ref.boxes[:, :6], atol=1e-6)
        assert np.allclose(normalize_angle(t.boxes[:, 6] - ref.boxes[:, 6]), 0, atol=1e-6)
        pts = ds.load_points(t, 3)
        assert pts.dtype == np.float32 and pts.shape[1] == 3
        assert np.allclose(pts, kitti.load_scan(scene, 3)[:, :3], atol=1e-3)


def test_world_frame_is_consistent(waymo, kitti):
    ds = WaymoSOT(waymo, category="vehicle", frame="world")
    for t in ds.tracklets:
        scene, ref = _ref(kitti, t)
        poses = ego_trajectory(range(FRAMES), scene, origin=ORIGIN)
        world = np.stack([boxes_to_world(b, poses[f])[0] for f, b in zip(ref.frames, ref.boxes)])
        assert np.allclose(t.boxes, world, atol=1e-6)
        for i in (0, FRAMES - 1):
            n_world = points_in_box(ds.load_points(t, i), t.boxes[i]).sum()
            n_sensor = points_in_box(kitti.load_scan(scene, t.frames[i]), ref.boxes[i]).sum()
            assert n_world == n_sensor


def test_scan_pose_carries_vehicle_boxes_into_the_world(waymo):
    """``scan_pose`` (ego_info, design §3.11) takes a vehicle-frame box centre to the same
    box in the world frame; in the world frame it is the identity."""
    vehicle = WaymoSOT(waymo, category="vehicle")
    world = WaymoSOT(waymo, category="vehicle", frame="world")
    for mine, theirs in zip(vehicle.tracklets, world.tracklets):
        for i in (0, len(mine.frames) - 1):
            pose = vehicle.scan_pose(mine, i)
            centre = pose[:3, :3] @ mine.boxes[i][:3] + pose[:3, 3]
            np.testing.assert_allclose(centre, theirs.boxes[i][:3], atol=1e-6)
            np.testing.assert_allclose(world.scan_pose(theirs, i), np.eye(4))


def test_difficulty_lists(waymo, kitti):
    ds = WaymoSOT(waymo, category="all")
    first_points = {}
    for t in ds.tracklets:
        scene, ref = _ref(kitti, t)
        first_points[t.id] = int(points_in_box(kitti.load_scan(scene, 0), ref.boxes[0]).sum())
    for cat, sizes in (("vehicle", (3, 3, 2)), ("pedestrian", (2, 1, 1))):
        levels = {}
        for diff, size in zip(("easy", "medium", "hard"), sizes):
            sub = WaymoSOT(waymo, category=cat, difficulty=diff)
            assert len(sub) == size and all(t.meta["difficulty"] == diff for t in sub.tracklets)
            levels[diff] = [first_points[t.id] for t in sub.tracklets]
        assert min(levels["easy"]) >= max(levels["medium"]) >= max(levels["hard"])
        assert min(levels["medium"]) >= max(levels["hard"])
    assert set(ds.difficulties().values()) == {"easy", "medium", "hard"}
    assert ds.stats()["vehicle"]["frames"] == 8 * FRAMES
    assert resolve_difficulty("validation") == "all"
    with pytest.raises(DataError, match="difficulty"):
        resolve_difficulty("extreme")


def _write_tiny_tree(root, diff_entries):
    seg = "segment-123_with_camera_labels"
    bench = root / "benchmark" / "validation" / "vehicle"
    bench.mkdir(parents=True)
    entries = [{"id": "abc", "segment_name": seg, "frame_range": [1, 3]}]
    (bench / "bench_list.json").write_text(json.dumps(entries))
    (bench / "hard.json").write_text(json.dumps(diff_entries))
    boxes = np.empty(4, dtype=object)
    ids = np.empty(4, dtype=object)
    for f in range(4):
        boxes[f] = np.array([[1.0 + f, 2.0, 3.0, 0.5, 4.0, 2.0, 1.5], [0, 0, 0, 0, 1, 1, 1]])
        ids[f] = np.array(["abc" if f != 2 else "zzz", "other"], dtype=object)
    (root / "gt_info").mkdir()
    np.savez_compressed(root / "gt_info" / f"{seg}.npz", bboxes=boxes, ids=ids)
    (root / "pc" / "raw_pc").mkdir(parents=True)
    clouds = {str(f): np.full((5, 3), float(f), dtype=np.float32) for f in (1, 3)}
    np.savez_compressed(root / "pc" / "raw_pc" / f"{seg}.npz", **clouds)
    return seg


def test_hand_written_tree_box_order_gaps_and_bare_ids(tmp_path):
    _write_tiny_tree(tmp_path, ["abc"])
    ds = WaymoSOT(tmp_path, category="vehicle")
    (t,) = ds.tracklets
    assert t.frames == [1, 3]  # frame 2 has no box of "abc"
    assert ds.scan_pose(t, 0) is None  # no ego_info: no pose (the hold does nothing)
    # [x, y, z, yaw, l, w, h] -> (x, y, z, w, l, h, yaw)
    assert np.allclose(t.boxes[0], [2.0, 2.0, 3.0, 2.0, 4.0, 1.5, 0.5])
    assert t.meta["difficulty"] == "hard" and t.meta["frame_range"] == [1, 3]
    assert np.array_equal(ds.load_points(t, 1), np.full((5, 3), 3.0, dtype=np.float32))
    with pytest.raises(ScanError, match="no frame 0"):
        ds.load_frame(t.scene, 0)
    with pytest.raises(DataError, match="ego_info"):
        WaymoSOT(tmp_path, category="vehicle", frame="world")


def test_bad_trees(tmp_path):
    with pytest.raises(DataError, match="not a LiDAR-SOT tree"):
        WaymoSOT(tmp_path)
    _write_tiny_tree(tmp_path, [])
    assert WaymoSOT(tmp_path, category="vehicle").tracklets[0].meta["difficulty"] == "unknown"
    (tmp_path / "gt_info" / "segment-123_with_camera_labels.npz").unlink()
    with pytest.raises(DataError, match="gt_info"):
        WaymoSOT(tmp_path, category="vehicle")


def test_build_dataset_dispatch(waymo):
    cfg = DataConfig(dataset="waymo", root=str(waymo), category="pedestrian")
    ds = build_dataset(cfg, "validation")
    assert isinstance(ds, WaymoSOT) and len(ds) == 4
    assert len(build_dataset(cfg, "easy")) == 2
    cfg.max_tracklets = 3
    assert len(build_dataset(cfg, "test", category="vehicle")) == 3


def _write_real_layout(root):
    """A hand-written tree in the real benchmark's layout: the ego drives 1.8 m per frame far
    from the world origin; a car 10 m ahead keeps pace, so in each vehicle frame it stays put.
    """
    seg = "segment-10203656353524179475_7625_000_7645_000_with_camera_labels"
    bench = root / "benchmark" / "validation" / "vehicle"
    bench.mkdir(parents=True)
    entry = {"id": "Xy7_q", "segment_name": seg, "frame_range": [0, 4]}
    (bench / "bench_list.json").write_text(json.dumps([entry]))
    (bench / "easy.json").write_text(json.dumps([entry]))
    box = [10.0, 0.0, 0.5, 0.0, 4.5, 2.0, 1.6]  # [x, y, z, yaw, l, w, h], vehicle frame
    yaw = 0.5
    rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    bboxes, ids, clouds, poses = np.empty(5, object), np.empty(5, object), {}, {}
    rng = np.random.default_rng(0)
    for f in range(5):
        bboxes[f] = np.array([box])
        ids[f] = np.array(["Xy7_q"], dtype=object)
        inside = rng.uniform([-2, -0.9, -0.7], [2, 0.9, 0.7], (40, 3)) + box[:3]
        clutter = rng.uniform([-40, -40, -1.5], [40, 40, 3], (200, 3))
        clouds[str(f)] = np.concatenate([inside, clutter]).astype(np.float32)
        pose = np.eye(4)
        pose[:3, :3] = rot
        pose[:3, 3] = [4000.0, 7000.0, 300.0] + rot @ [1.8 * f, 0.0, 0.0]
        poses[str(f)] = pose
    for name, data in (("gt_info", {"bboxes": bboxes, "ids": ids}), ("ego_info", poses)):
        (root / name).mkdir()
        np.savez_compressed(root / name / f"{seg}.npz", **data)
    (root / "pc" / "raw_pc").mkdir(parents=True)
    np.savez_compressed(root / "pc" / "raw_pc" / f"{seg}.npz", **clouds)
    return rot


def test_real_layout_vehicle_and_world_frames(tmp_path):
    rot = _write_real_layout(tmp_path)
    (t,) = WaymoSOT(tmp_path, category="vehicle").tracklets
    # as given: (x, y, z, w, l, h, yaw), the same box every frame, no jump
    np.testing.assert_allclose(t.boxes, np.tile([10.0, 0.0, 0.5, 2.0, 4.5, 1.6, 0.0], (5, 1)))
    ds = WaymoSOT(tmp_path, category="vehicle", frame="ego")  # the same as "vehicle"
    np.testing.assert_allclose(ds.tracklets[0].boxes, t.boxes)
    assert points_in_box(ds.load_points(t, 2), t.boxes[2]).sum() == 40
    world = WaymoSOT(tmp_path, category="vehicle", frame="world")
    (w,) = world.tracklets
    # world = pose · box: 4000 + R (10 + 1.8 f, 0, 0.5), yaw 0.5; 1.8 m between frames
    for f in range(5):
        expected = np.array([4000.0, 7000.0, 300.0]) + rot @ [10.0 + 1.8 * f, 0.0, 0.5]
        np.testing.assert_allclose(w.boxes[f, :3], expected, atol=1e-9)
    assert w.boxes[0, 6] == pytest.approx(0.5)
    np.testing.assert_allclose(np.linalg.norm(np.diff(w.boxes[:, :3], axis=0), axis=1), 1.8)
    assert points_in_box(world.load_points(w, 3), w.boxes[3]).sum() == 40
