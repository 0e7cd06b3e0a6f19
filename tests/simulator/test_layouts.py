"""KITTI-format world -> nuScenes / Waymo LiDAR-SOT layouts (mcstn.simulator.layouts)."""

from __future__ import annotations

import argparse
import json
import re

import numpy as np
import pytest

from mcstn.data.calibration import KittiCalibration
from mcstn.data.kitti import KittiTracking
from mcstn.data.labels import label_from_box, write_labels
from mcstn.data.scans import write_bin
from mcstn.errors import DataError
from mcstn.geometry.boxes import normalize_angle
from mcstn.simulator.layouts import (
    boxes_to_world,
    convert_world,
    ego_trajectory,
    register_format_options,
    run_format,
)
from mcstn.simulator.nuscenes_layout import token

HEX32 = re.compile(r"^[0-9a-f]{32}$")
# (track id, class, global start (x, y, z), velocity (m/s), yaw0, yaw rate, (w, l, h), points)
TRACKS = [
    (0, "Car", (8.0, 2.0, -0.9), (3.0, 0.5, 0.0), 0.2, 0.3, (1.8, 4.2, 1.5), 60),
    (1, "Pedestrian", (5.0, -3.0, -0.8), (0.0, 1.2, 0.0), 1.0, -0.2, (0.6, 0.8, 1.7), 20),
]


def make_world(root, scenes=(0, 1), frames=11, tracks=TRACKS, seed=0):
    """A tiny KITTI tracking tree whose objects move linearly (yaw at constant rate) in the
    world frame of :func:`ego_trajectory`; points sampled inside each box + background."""
    rng = np.random.default_rng(seed)
    calib = KittiCalibration.default()
    for scene in scenes:
        poses = ego_trajectory(range(frames), scene)
        labels = []
        for f in range(frames):
            pts = [rng.uniform([-30, -30, -2], [30, 30, 2], size=(100, 3))]
            for tid, cls, p0, v, yaw0, rate, size, npts in tracks:
                centre_s = np.asarray(p0) + np.array([0.5 * tid, 0.0, 0.0])
                world_start = boxes_to_world(np.r_[centre_s, size, yaw0], poses[0])[0]
                t = 0.1 * f
                world = world_start.copy()
                world[:3] += np.asarray(v) * t
                world[6] += rate * t
                box = _world_to_sensor(world, poses[f])
                labels.append(label_from_box(box, calib, f, tid, cls))
                n = npts(f) if callable(npts) else npts
                if n:
                    local = rng.uniform(-0.45, 0.45, size=(n, 3)) * np.array(size)[[1, 0, 2]]
                    c, s = np.cos(box[6]), np.sin(box[6])
                    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
                    pts.append(local @ rot.T + box[:3])
            cloud = np.concatenate(pts)
            cloud = np.c_[cloud, rng.uniform(0, 1, len(cloud))]
            write_bin(root / "velodyne" / f"{scene:04d}" / f"{f:06d}.bin", cloud)
        write_labels(root / "label_02" / f"{scene:04d}.txt", labels)
        calib.write(root / "calib" / f"{scene:04d}.txt")
    return root


def _world_to_sensor(box, pose):
    out = np.asarray(box, dtype=np.float64).copy()
    out[:3] = (box[:3] - pose[:3, 3]) @ pose[:3, :3]
    out[6] = normalize_angle(box[6] - np.arctan2(pose[1, 0], pose[0, 0]))
    return out


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    return make_world(tmp_path_factory.mktemp("kitti"))


@pytest.fixture(scope="module")
def nus(world, tmp_path_factory):
    out = tmp_path_factory.mktemp("nus")
    return out, convert_world(world, out, format="nuscenes")


def _table(root, name, version="v1.0-trainval"):
    return json.loads((root / version / f"{name}.json").read_text())


def test_token_is_32_hex_and_deterministic():
    assert HEX32.match(token("a", 1)) and token("a", 1) == token("a", 1) != token("a", 2)


def test_ego_trajectory_is_rigid_and_starts_per_scene():
    poses = ego_trajectory(range(20), scene=1, speed=5.0, yaw_rate=0.1)
    rot = poses[:, :3, :3]
    assert np.allclose(rot @ rot.transpose(0, 2, 1), np.eye(3), atol=1e-12)
    steps = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    assert np.allclose(steps, 0.5, atol=1e-3)  # 5 m/s at 10 Hz (chord of a gentle arc)
    yaws = np.arctan2(poses[:, 1, 0], poses[:, 0, 0])
    assert np.allclose(np.diff(yaws), 0.01)
    assert not np.allclose(poses[0], ego_trajectory([0], scene=0)[0])


def test_nuscenes_tables(nus):
    root, summary = nus
    assert summary["scenes"] == 2 and summary["sweeps"] == 22 and summary["samples"] == 6
    scenes = _table(root, "scene")
    assert [s["name"] for s in scenes] == ["scene-0000", "scene-0001"]
    samples = {s["token"]: s for s in _table(root, "sample")}
    sds = _table(root, "sample_data")
    by_tok = {d["token"]: d for d in sds}
    for table in ("scene", "sample", "sample_data", "sample_annotation", "instance", "ego_pose"):
        assert all(HEX32.match(r["token"]) for r in _table(root, table))
    # key frames every 5th sweep: frames 0, 5, 10 -> 2 Hz samples
    for scene in scenes:
        first = scene["first_sample_token"]
        (tok,) = [d["token"] for d in sds if d["sample_token"] == first and d["is_key_frame"]]
        chain = []
        while tok:
            chain.append(by_tok[tok])
            tok = by_tok[tok]["next"]
        assert len(chain) == 11
        assert [d["is_key_frame"] for d in chain] == [i % 5 == 0 for i in range(11)]
        assert np.all(np.diff([d["timestamp"] for d in chain]) == 100_000)
        keys = [d for d in chain if d["is_key_frame"]]
        assert np.all(np.diff([samples[d["sample_token"]]["timestamp"] for d in keys]) == 500_000)
        assert all(d["filename"].startswith("samples/LIDAR_TOP/") for d in keys)
        assert all(
            d["filename"].startswith("sweeps/LIDAR_TOP/") for d in chain if not d["is_key_frame"]
        )
    cats = {c["token"]: c["name"] for c in _table(root, "category")}
    assert sorted(cats[i["category_token"]] for i in _table(root, "instance")) == [
        "human.pedestrian.adult",
        "human.pedestrian.adult",
        "vehicle.car",
        "vehicle.car",
    ]
    splits = json.loads((root / "splits.json").read_text())
    assert splits["val"] == ["scene-0001"] and splits["train_track"] == ["scene-0000"]


def test_nuscenes_scans_match_kitti(nus, world):
    root, _ = nus
    kitti = KittiTracking(world, split="all", category="all")
    sds = _table(root, "sample_data")
    for d in sds:
        raw = np.fromfile(root / d["filename"], dtype="<f4")
        assert raw.size % 5 == 0
        cloud = raw.reshape(-1, 5)
        assert cloud[:, 4].min() >= 0 and cloud[:, 4].max() <= 31
        assert cloud[:, 3].max() <= 255.0
    first = [d for d in sds if d["prev"] == ""]
    assert len(first) == 2
    cloud = np.fromfile(root / first[1]["filename"], dtype="<f4").reshape(-1, 5)
    assert np.array_equal(cloud[:, :3], kitti.load_scan(1, 0)[:, :3])
    anns = _table(root, "sample_annotation")
    assert len(anns) == 2 * 2 * 3  # 2 scenes x 2 objects x 3 key frames
    assert min(a["num_lidar_pts"] for a in anns) >= 20


def test_waymo_tree(world, tmp_path):
    summary = convert_world(world, tmp_path, format="waymo-sot")
    assert summary["bench"] == {
        "vehicle": {"easy": 1, "medium": 1, "hard": 0},
        "pedestrian": {"easy": 1, "medium": 1, "hard": 0},
    }
    seg = "segment-synthetic-0000_with_camera_labels"
    bench = json.loads((tmp_path / "benchmark/validation/vehicle/bench_list.json").read_text())
    assert bench[0] == {"id": "0", "segment_name": seg, "frame_range": [0, 10]}
    with np.load(tmp_path / "pc/raw_pc" / f"{seg}.npz") as pc:
        assert sorted(pc.files, key=int) == [str(f) for f in range(11)] and pc["3"].shape[1] == 3
    with np.load(tmp_path / "gt_info" / f"{seg}.npz", allow_pickle=True) as gt:
        assert len(gt["bboxes"]) == 11 and gt["bboxes"][4].shape == (2, 7)
        assert list(gt["ids"][4]) == ["0", "1"]
    with np.load(tmp_path / "ego_info" / f"{seg}.npz") as ego:
        assert np.allclose(ego["7"], ego_trajectory([7], 0, origin=(30.0, -20.0, 0.0))[0])


def test_unknown_format_and_format_options(world, tmp_path):
    with pytest.raises(DataError, match="unknown format"):
        convert_world(world, tmp_path, format="argoverse")
    parser = argparse.ArgumentParser()
    register_format_options(parser)
    args = parser.parse_args([])
    assert args.format == "kitti" and run_format(args, world, tmp_path) is None
    args = parser.parse_args(["--format", "nuscenes", "--nuscenes-version", "v1.0-mini"])
    summary = run_format(args, world, tmp_path / "nus")
    assert summary["version"] == "v1.0-mini"
    assert (tmp_path / "nus" / "v1.0-mini" / "scene.json").is_file()


def test_generated_world_round_trips(tmp_path):
    synthetic = pytest.importorskip("mcstn.simulator")
    from mcstn.data.nuscenes import NuScenesTracking
    from mcstn.data.waymo_sot import WaymoSOT

    sensor = synthetic.LidarSensor(n_beams=16, n_azimuth=256)
    synthetic.generate_world(tmp_path / "k", scenes=1, frames=11, seed=0, sensor=sensor)
    kitti = KittiTracking(tmp_path / "k", split="all", category="all")
    convert_world(tmp_path / "k", tmp_path / "n", format="nuscenes")
    convert_world(tmp_path / "k", tmp_path / "w", format="waymo-sot")
    nus = NuScenesTracking(tmp_path / "n", split="all", category="all", skip_empty_first=False)
    way = WaymoSOT(tmp_path / "w", category="all", frame="ego")
    refs = {str(t.track_id): t for t in kitti.tracklets}
    assert len(nus.tracklets) >= 1 and len(way.tracklets) >= 1
    for t in nus.tracklets:
        ref = refs[_kitti_id(t, refs)]
        for f, box, scored in zip(t.frames, t.boxes, t.meta["scored"]):
            if scored:
                expected = ref.boxes[ref.frames.index(f)]
                assert np.allclose(box[:6], expected[:6], atol=1e-6)
                assert abs(normalize_angle(box[6] - expected[6])) < 1e-6
    for t in way.tracklets:
        ref = refs[t.track_id]
        assert np.allclose(t.boxes[:, :6], ref.boxes[:, :6], atol=1e-6)


def _kitti_id(track, refs):
    """The KITTI track id of a converted nuScenes instance (tokens hash the id)."""
    (tid,) = [k for k in refs if token("instance", 0, k) == track.meta["instance_token"]]
    return tid
