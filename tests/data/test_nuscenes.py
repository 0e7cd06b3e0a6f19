"""nuScenes reader (mcstn.data.nuscenes) on trees written by mcstn.simulator.layouts."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mcstn.config.schema import DataConfig
from mcstn.data.calibration import KittiCalibration
from mcstn.data.kitti import KittiTracking
from mcstn.data.labels import label_from_box, write_labels
from mcstn.data.nuscenes import (
    NuScenesTracking,
    global_to_sensor,
    interpolate_pose,
    quat_from_yaw,
    quat_yaw,
)
from mcstn.data.nuscenes_tables import read_split_file, scene_splits, tracking_class
from mcstn.data.registry import build_dataset
from mcstn.data.tracklets import TrackingDataset
from mcstn.errors import DataError, ScanError
from mcstn.evaluation.results import EvaluationResult
from mcstn.geometry.boxes import normalize_angle, points_in_box
from mcstn.simulator.layouts import boxes_to_world, convert_world, ego_trajectory

# objects move linearly (yaw at a constant rate) in the world frame of ego_trajectory, so the
# interpolation between key frames is exact
TRACKS = [
    dict(tid=0, cls="Car", p0=(8, 2, -0.9), v=(3, 0.5, 0.1), yaw0=0.2, rate=0.3,
         size=(1.8, 4.2, 1.5)),
    dict(tid=1, cls="Pedestrian", p0=(5, -3, -0.8), v=(0, 1.2, 0), yaw0=3.0, rate=0.5,
         size=(0.6, 0.8, 1.7), npts=20),
    dict(tid=2, cls="Car", p0=(-10, 6, -0.9), v=(1, 0, 0), yaw0=-1.0, rate=0, size=(1.7, 4, 1.4),
         npts=0),  # no points at all: skipped (first box empty)
    dict(tid=3, cls="Van", p0=(15, -6, -0.7), v=(-2, 0, 0), yaw0=2.5, rate=-0.4, size=(2, 5, 2.2)),
    dict(tid=4, cls="Cyclist", p0=(3, 8, -0.8), v=(2, -1, 0), yaw0=-3.0, rate=-0.6,
         size=(0.7, 1.8, 1.7), frames=[0, 1, 2, 3, 4, 10]),  # unlabelled at key frame 5
]  # fmt: skip
FRAMES = 11


def _world_to_sensor(box, pose):
    out = np.asarray(box, dtype=np.float64).copy()
    out[:3] = (box[:3] - pose[:3, 3]) @ pose[:3, :3]
    out[6] = normalize_angle(box[6] - np.arctan2(pose[1, 0], pose[0, 0]))
    return out


def make_world(root, scenes=(0, 1, 2), seed=0):
    rng = np.random.default_rng(seed)
    calib = KittiCalibration.default()
    for scene in scenes:
        poses = ego_trajectory(range(FRAMES), scene)
        labels = []
        for f in range(FRAMES):
            pts = [rng.uniform([-30, -30, -2], [30, 30, 2], size=(100, 3))]
            for tr in TRACKS:
                if f not in tr.get("frames", range(FRAMES)):
                    continue
                start = boxes_to_world(np.r_[tr["p0"], tr["size"], tr["yaw0"]], poses[0])[0]
                world = start.copy()
                world[:3] += np.asarray(tr["v"]) * 0.1 * f
                world[6] += tr["rate"] * 0.1 * f
                box = _world_to_sensor(world, poses[f])
                labels.append(label_from_box(box, calib, f, tr["tid"], tr["cls"]))
                n = tr.get("npts", 50)
                if n:
                    half = 0.45 * np.array(tr["size"])[[1, 0, 2]]
                    local = rng.uniform(-half, half, size=(n, 3))
                    c, s = np.cos(box[6]), np.sin(box[6])
                    pts.append(local @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + box[:3])
            cloud = np.concatenate(pts)
            cloud = np.c_[cloud, rng.uniform(0, 1, len(cloud))].astype(np.float32)
            path = root / "velodyne" / f"{scene:04d}" / f"{f:06d}.bin"
            path.parent.mkdir(parents=True, exist_ok=True)
            cloud.tofile(path)
        write_labels(root / "label_02" / f"{scene:04d}.txt", labels)
        calib.write(root / "calib" / f"{scene:04d}.txt")
    return root


@pytest.fixture(scope="module")
def kitti(tmp_path_factory):
    root = make_world(tmp_path_factory.mktemp("kitti"))
    return KittiTracking(root, split="all", category="all")


@pytest.fixture(scope="module")
def nus(kitti, tmp_path_factory):
    out = tmp_path_factory.mktemp("nus")
    convert_world(kitti.root, out, format="nuscenes")
    return out


def _kitti_track(kitti, scene, track_id):
    (t,) = [t for t in kitti.tracklets if t.scene == scene and t.track_id == track_id]
    return t


def _assert_boxes_close(a, b, atol=1e-6):
    a, b = np.asarray(a), np.asarray(b)
    assert np.allclose(a[..., :6], b[..., :6], atol=atol)
    assert np.allclose(normalize_angle(a[..., 6] - b[..., 6]), 0.0, atol=atol)


def test_protocol_and_classes(nus):
    ds = NuScenesTracking(nus, split="all", category="all")
    assert isinstance(ds, TrackingDataset) and ds.name == "nuscenes"
    assert ds.version == "v1.0-trainval"
    assert {(t.category, t.scene) for t in ds.tracklets} == {
        (c, f"scene-{s:04d}") for c in ("car", "pedestrian", "truck", "bicycle") for s in range(3)
    }
    assert tracking_class("human.pedestrian.police_officer") == "pedestrian"
    assert tracking_class("vehicle.bus.rigid") == "bus" and tracking_class("animal") is None
    with pytest.raises(DataError, match="unknown nuScenes class"):
        NuScenesTracking(nus, split="all", category="Van")


TRACK_OF = {"car": 0, "pedestrian": 1, "truck": 3, "bicycle": 4}


def test_key_frame_boxes_round_trip(nus, kitti):
    ds = NuScenesTracking(nus, split="all", category="all")
    for t in ds.tracklets:
        ref = _kitti_track(kitti, int(t.scene[-4:]), TRACK_OF[t.category])
        scored = np.asarray(t.meta["scored"])
        key = [ref.frames.index(f) for f, s in zip(t.frames, scored) if s]
        assert len(key) == (2 if t.category == "bicycle" else 3)
        _assert_boxes_close(t.boxes[scored], ref.boxes[key])


def test_key_frame_selection_and_scored_flags(nus):
    ds = NuScenesTracking(nus, split="all", category="car,bicycle")
    for t in ds.tracklets:
        assert t.frames == list(range(FRAMES))
        assert len(t.meta["sample_data_tokens"]) == len(t) == len(t.meta["scored"])
        assert np.all(np.diff(t.meta["timestamps"]) == 100_000)
        expected = [0, 5, 10] if t.category == "car" else [0, 10]  # bicycle: no box at 5
        assert [f for f, s in zip(t.frames, t.meta["scored"]) if s] == expected
        npts = [n for n, s in zip(t.meta["num_lidar_pts"], t.meta["scored"]) if s]
        assert all(n >= 40 for n in npts)
        assert all(n == -1 for n, s in zip(t.meta["num_lidar_pts"], t.meta["scored"]) if not s)
    assert ds.num_scored_frames == 3 * (3 + 2) and ds.num_frames == 3 * 2 * FRAMES


def test_interpolated_frames_match_linear_motion(nus, kitti):
    ds = NuScenesTracking(nus, split="all", category="all")
    for t in ds.tracklets:
        ref = _kitti_track(kitti, int(t.scene[-4:]), TRACK_OF[t.category])
        truth = boxes_truth(ref, t.frames)
        _assert_boxes_close(t.boxes, truth, atol=1e-6)


def boxes_truth(ref, frames):
    """Ground-truth sensor boxes of a linear-in-world track at ``frames`` (also unlabelled ones:
    extrapolated from the labelled frames by the known linear motion)."""
    scene = int(ref.scene)
    poses = ego_trajectory(range(FRAMES), scene)
    world = np.stack([boxes_to_world(b, poses[f])[0] for f, b in zip(ref.frames, ref.boxes)])
    f0, f1 = ref.frames[0], ref.frames[1]
    rate = (world[1] - world[0]) / (f1 - f0)
    rate[6] = normalize_angle(world[1, 6] - world[0, 6]) / (f1 - f0)
    out = []
    for f in frames:
        w = world[0] + rate * (f - f0)
        out.append(_world_to_sensor(w, poses[f]))
    return np.stack(out)


def test_interpolation_midpoint_shortest_arc():
    c, q = interpolate_pose([0, 0, 0], quat_from_yaw(3.0), [2, 4, -2], quat_from_yaw(-3.0), 0.5)
    assert np.allclose(c, [1, 2, -1])
    assert abs(abs(quat_yaw(q)) - np.pi) < 1e-9  # through pi, not through 0
    c, q = interpolate_pose([0, 0, 0], quat_from_yaw(0.2), [1, 0, 0], quat_from_yaw(0.8), 0.25)
    assert np.allclose(c, [0.25, 0, 0]) and np.isclose(quat_yaw(q), 0.35)


def test_global_to_sensor_inverts_known_pose():
    ego = {"translation": [10.0, 5.0, 0.5], "rotation": quat_from_yaw(0.5).tolist()}
    cs = {"translation": [1.0, 0.0, 1.8], "rotation": quat_from_yaw(-np.pi / 2).tolist()}
    # a box 3 m in front of the sensor, heading along the sensor x axis
    sensor_box = np.array([3.0, 0.0, 0.0, 2.0, 4.0, 1.5, 0.0])
    yaw_s = 0.5 - np.pi / 2
    centre = np.array([10.0, 5.0, 0.5]) + np.array([np.cos(0.5), np.sin(0.5), 0]) * 1.0
    centre = centre + np.array([0, 0, 1.8]) + 3.0 * np.array([np.cos(yaw_s), np.sin(yaw_s), 0])
    out = global_to_sensor(centre, [2.0, 4.0, 1.5], quat_from_yaw(yaw_s), ego, cs)
    _assert_boxes_close(out[0], sensor_box, atol=1e-9)


def test_size_comes_from_the_earlier_key_frame(nus, tmp_path):
    import shutil

    root = tmp_path / "nus"
    shutil.copytree(nus, root)
    path = root / "v1.0-trainval" / "sample_annotation.json"
    anns = json.loads(path.read_text())
    by_tok = {a["token"]: a for a in anns}
    first = [a for a in anns if a["prev"] == ""][0]
    second = by_tok[first["next"]]
    second["size"] = [9.0, 9.0, 9.0]
    path.write_text(json.dumps(anns))
    ds = NuScenesTracking(root, split="all", category="all")
    (t,) = [t for t in ds.tracklets if t.meta["instance_token"] == first["instance_token"]]
    i0 = t.meta["annotation_tokens"].index(first["token"])
    i1 = t.meta["annotation_tokens"].index(second["token"])
    assert np.allclose(t.boxes[i0:i1, 3:6], first["size"])
    assert np.allclose(t.boxes[i1, 3:6], 9.0)


def test_empty_first_box_is_skipped(nus):
    ds = NuScenesTracking(nus, split="all", category="car")
    assert len(ds.tracklets) == 3 and len(ds.skipped_empty) == 3
    kept = NuScenesTracking(nus, split="all", category="car", skip_empty_first=False)
    assert len(kept.tracklets) == 6
    assert any(t.meta["num_lidar_pts"][0] == 0 for t in kept.tracklets)


def test_key_frames_only(nus, kitti):
    ds = NuScenesTracking(nus, split="all", category="all", key_frames_only=True)
    for t in ds.tracklets:
        assert all(t.meta["scored"])
        assert t.frames == ([0, 10] if t.category == "bicycle" else [0, 5, 10])
    assert ds.num_frames == 3 * (3 + 3 + 3 + 2)


def test_splits_from_file(nus, tmp_path):
    splits = read_split_file(nus / "splits.json")
    assert splits["val"] == ["scene-0002"] and splits["train_track"] == ["scene-0000", "scene-0001"]
    ds = NuScenesTracking(nus, split="val", category="car", split_file=nus / "splits.json")
    assert {t.scene for t in ds.tracklets} == {"scene-0002"}
    yml = tmp_path / "splits.yaml"
    yml.write_text("mine:\n  - scene-0001\n  - scene-0099\n")
    ds = NuScenesTracking(nus, split="mine", category="pedestrian", split_file=yml)
    assert [t.scene for t in ds.tracklets] == ["scene-0001"]
    ds = NuScenesTracking(nus, split=["scene-0000", "scene-0002"], category="pedestrian")
    assert [t.scene for t in ds.tracklets] == ["scene-0000", "scene-0002"]
    with pytest.raises(DataError, match="unknown nuScenes split"):
        NuScenesTracking(nus, split="nope", split_file=yml)
    bad = tmp_path / "bad.yaml"
    bad.write_text("val: scene-0001\n")
    with pytest.raises(DataError, match="split file"):
        read_split_file(bad)
    with pytest.raises(DataError, match="none of the scenes"):
        NuScenesTracking(nus, split=["scene-0042"])


def test_splits_without_devkit_or_file():
    try:
        import nuscenes  # noqa: F401
    except ImportError:
        with pytest.raises(DataError, match="split_file"):
            scene_splits(None)
    else:
        assert len(scene_splits(None)["val"]) == 150


def test_points_are_the_sensor_frame_scans(nus, kitti):
    ds = NuScenesTracking(nus, split="all", category="car")
    t = ds.tracklets[0]
    scene = int(t.scene[-4:])
    for i in (0, 3, 5):
        pts = ds.load_points(t, i)
        assert pts.dtype == np.float32 and pts.shape[1] == 4
        assert np.array_equal(pts[:, :3], kitti.load_scan(scene, t.frames[i])[:, :3])
        if t.meta["scored"][i]:
            assert points_in_box(pts, t.boxes[i]).sum() == t.meta["num_lidar_pts"][i]


def test_missing_scan(nus, tmp_path):
    import shutil

    root = tmp_path / "nus"
    shutil.copytree(nus, root)
    ds = NuScenesTracking(root, split="all", category="car")
    t = ds.tracklets[0]
    ds.scan_path(t.meta["sample_data_tokens"][2]).unlink()
    with pytest.raises(ScanError, match="not found"):
        ds.load_points(t, 2)
    flag = NuScenesTracking(root, split="all", category="car", missing="flag")
    assert flag.load_points(t, 2).shape == (0, 4) and len(flag.missing_frames) == 1


def test_bad_roots(tmp_path):
    with pytest.raises(DataError, match="no nuScenes tables"):
        NuScenesTracking(tmp_path, split="all")
    (tmp_path / "v1.0-mini").mkdir()
    (tmp_path / "v1.0-mini" / "scene.json").write_text("{not json")
    with pytest.raises(DataError, match="cannot read"):
        NuScenesTracking(tmp_path, split="all")


def test_version_folder_as_root(nus):
    ds = NuScenesTracking(nus / "v1.0-trainval", split="all", category="truck")
    assert len(ds.tracklets) == 3 and ds.load_points(ds.tracklets[0], 0).shape[1] == 4


def test_build_dataset_dispatch(nus):
    cfg = DataConfig(
        dataset="nuscenes",
        root=str(nus),
        category="pedestrian",
        split_file=str(nus / "splits.json"),
    )
    ds = build_dataset(cfg, "train_track")
    assert isinstance(ds, NuScenesTracking)
    assert [t.scene for t in ds.tracklets] == ["scene-0000", "scene-0001"]
    cfg.key_frames_only, cfg.max_tracklets = True, 1
    ds = build_dataset(cfg, "val", category="car")
    assert len(ds.tracklets) == 1 and ds.tracklets[0].frames == [0, 5, 10]


def test_only_scored_frames_are_evaluated(nus):
    from mcstn.evaluation.runner import run_to_result
    from mcstn.tracking.lockstep import TrackletRun

    ds = NuScenesTracking(nus, split="all", category="car,bicycle")
    shift = np.array([0.3, 0, 0, 0, 0, 0, 0])
    tracklets = []
    for t in ds.tracklets:
        run = TrackletRun(t)
        for box in t.boxes:
            run.add(box + shift, 1.0, 10, False, False)
        tracklets.append(run_to_result(run))
    scored = EvaluationResult(tracklets)
    assert sum(len(t) for t in ds.tracklets) == ds.num_frames
    assert scored.num_frames() == ds.num_scored_frames == 3 * 3 + 3 * 2
    assert scored.num_frames("bicycle") == 6
    assert np.allclose(scored.distances(), 0.3)
    for t in scored.tracklets:
        assert len(t.iou_exact) == len(t.gt_boxes) == len(t.frame_indices) == len(t)


def test_scan_pose_carries_sensor_boxes_to_the_global_annotations(nus):
    """Each sweep's sensor pose (ego pose after calibrated sensor) takes a tracklet's
    sensor-frame box centre to the annotation's global translation (design §3.11)."""
    dataset = NuScenesTracking(nus, split="all", category="all")
    table = json.loads((dataset.tables.table_dir / "sample_annotation.json").read_text())
    annotations = {record["token"]: record for record in table}
    checked = 0
    for tracklet in dataset.tracklets[:4]:
        for index, token in enumerate(tracklet.meta["annotation_tokens"]):
            if token is None:
                continue
            pose = dataset.scan_pose(tracklet, index)
            centre = pose[:3, :3] @ tracklet.boxes[index][:3] + pose[:3, 3]
            annotation = annotations[token]
            np.testing.assert_allclose(centre, annotation["translation"], atol=1e-6)
            checked += 1
    assert checked >= 8
