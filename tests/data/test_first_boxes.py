"""First boxes from labels (:mod:`mcstn.data.first_boxes`): the readers' own sensor-frame boxes
of one frame, written as the ``--boxes`` CSV of ``mcstn track`` and read back by it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mcstn.cli.track_targets import read_boxes_csv
from mcstn.data.first_boxes import (
    count_points,
    dataset_scenes,
    first_boxes_csv,
    frame_boxes,
    write_first_boxes,
)
from mcstn.data.kitti import KittiTracking
from mcstn.data.nuscenes import NuScenesTracking
from mcstn.data.waymo_sot import WaymoSOT
from mcstn.errors import DataError
from mcstn.geometry import points_in_box

PANDASET = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "pandaset_kitti"


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """Two tiny synthetic scenes (4 frames, coarse azimuth) in the KITTI, nuScenes and Waymo
    LiDAR-SOT layouts."""
    from mcstn.simulator import LidarSensor, generate_world
    from mcstn.simulator.layouts import convert_world

    base = tmp_path_factory.mktemp("first_boxes")
    generate_world(base / "kitti", scenes=2, frames=4, seed=11, sensor=LidarSensor(n_azimuth=300))
    convert_world(base / "kitti", base / "nus", format="nuscenes")
    convert_world(base / "kitti", base / "waymo", format="waymo-sot")
    return base


def _expected(dataset, scene, frame) -> dict[int, np.ndarray]:
    """track id -> the reader's box of ``frame``, straight from its tracklets."""
    return {
        int(t.track_id): t.boxes[t.frames.index(frame)]
        for t in dataset.tracklets
        if str(t.scene) == str(scene) and frame in t.frames
    }


@pytest.mark.parametrize("frame", [0, 3])
def test_kitti_first_boxes_are_the_readers_boxes_of_that_frame(world, tmp_path, frame):
    dataset = KittiTracking(world / "kitti", split="all", category="all")
    expected = _expected(dataset, 1, frame)
    assert expected, "the world should label objects in scene 1"
    boxes = frame_boxes(dataset, frame, scene=1)
    assert [int(b.track_id) for b in boxes] == list(expected)
    path = write_first_boxes(tmp_path / "first.csv", boxes)
    targets = read_boxes_csv(path)  # what mcstn track --boxes reads
    assert [t.track_id for t in targets] == list(expected)
    by_id = {t.track_id: t.category for t in dataset.tracklets if str(t.scene) == "1"}
    assert [t.category for t in targets] == [by_id[t.track_id] for t in targets]
    for target in targets:
        np.testing.assert_allclose(target.box, expected[target.track_id], atol=1e-6)
    # not the label file's camera-frame rows: KITTI labels are (h, w, l) bottom centres
    assert path.read_text().splitlines()[0] == "track_id,class,x,y,z,w,l,h,yaw"


def test_points_are_counted_in_the_frames_own_scan(world):
    dataset = KittiTracking(world / "kitti", split=[0], category="Car")
    boxes = frame_boxes(dataset, 2)
    count_points(dataset, boxes)
    scan = dataset.load_scan(0, 2)[:, :3]
    for b in boxes:
        assert b.points == int(points_in_box(scan, b.box).sum())
    assert max(b.points for b in boxes) > 20


def test_nuscenes_and_waymo_readers_give_the_kitti_boxes_back(world):
    """The three layouts of one world: each reader's own conversion (nuScenes: global boxes
    through the ego and sensor poses; Waymo: its x, y, z, yaw, l, w, h fields) ends at the
    same sensor-frame boxes."""
    kitti = frame_boxes(KittiTracking(world / "kitti", split=[0], category="Car"), 0)
    nus_set = NuScenesTracking(world / "nus", split="scene-0000", category="car")
    nus = frame_boxes(nus_set, 0)
    waymo_set = WaymoSOT(world / "waymo", category="vehicle")
    waymo = frame_boxes(waymo_set, 0, scene=dataset_scenes(waymo_set)[0])

    def ordered(boxes):
        arr = np.array([b.box for b in boxes])
        return arr[np.lexsort(arr[:, :2].T)]

    reference = ordered(kitti)
    for other in (nus, waymo):
        got = ordered(other)
        assert got.shape == reference.shape
        np.testing.assert_allclose(got[:, :6], reference[:, :6], atol=1e-4)
        yaw_gap = np.angle(np.exp(1j * (got[:, 6] - reference[:, 6])))
        np.testing.assert_allclose(yaw_gap, 0.0, atol=1e-4)
    assert {b.category for b in nus} == {"car"} and {b.category for b in waymo} == {"vehicle"}


def test_several_scenes_need_one_named_and_an_unlabelled_frame_says_which_are(world):
    dataset = KittiTracking(world / "kitti", split="all", category="all")
    with pytest.raises(DataError, match="--scene 0"):
        frame_boxes(dataset, 0)
    with pytest.raises(DataError, match=r"labelled frames: 0-3"):
        frame_boxes(dataset, 7, scene=0)
    with pytest.raises(DataError, match="scene 5 has no tracklet"):
        frame_boxes(dataset, 0, scene=5)
    assert frame_boxes(dataset, 0, scene="0")  # a scene index given as text


def test_ids_that_are_not_numbers_are_numbered_and_kept_as_label_id(world, tmp_path):
    """mcstn track --boxes wants whole-number ids: nuScenes instance tokens are numbered in
    the reader's order, the token kept in a last label_id column (which track ignores)."""
    dataset = NuScenesTracking(world / "nus", split="scene-0000", category="car,pedestrian")
    boxes = frame_boxes(dataset, 0)
    path = write_first_boxes(tmp_path / "nus.csv", boxes)
    lines = path.read_text().splitlines()
    assert lines[0] == "track_id,class,x,y,z,w,l,h,yaw,label_id"
    assert [line.split(",")[-1] for line in lines[1:]] == [b.track_id for b in boxes]
    targets = read_boxes_csv(path)
    assert [t.track_id for t in targets] == list(range(len(boxes)))
    for target, first in zip(targets, boxes):
        np.testing.assert_allclose(target.box, first.box, atol=1e-6)
    # a KITTI id labelled with two classes cannot be a track_id twice: numbered too
    kitti = frame_boxes(KittiTracking(world / "kitti", split=[0], category="all"), 0)
    twin = type(kitti[0].tracklet)(
        "kitti", 0, kitti[0].tracklet.track_id, "Misc", [0], [kitti[0].box]
    )
    kitti.append(type(kitti[0])(twin, 0))
    lines = first_boxes_csv(kitti).splitlines()
    assert [line.split(",")[0] for line in lines[1:]] == [str(k) for k in range(len(kitti))]
    assert "e-" not in lines[1] and ",-0," not in lines[1]


@pytest.mark.skipif(not (PANDASET / "label_02").is_dir(), reason="../shared is absent")
def test_pandaset_frame_0_car_0_holds_its_known_points(tmp_path):
    """../shared/data/README.md: frame 0's Car 0 holds 1744 points strictly inside, track 3
    1424. The box is read back from the CSV, as mcstn track reads it."""
    dataset = KittiTracking(PANDASET, split=[0], category="Car,Pedestrian")
    boxes = frame_boxes(dataset, 0)
    targets = {t.track_id: t for t in read_boxes_csv(write_first_boxes(tmp_path / "f.csv", boxes))}
    scan = dataset.load_scan(0, 0)[:, :3]
    assert int(points_in_box(scan, targets[0].box).sum()) == 1744
    assert int(points_in_box(scan, targets[3].box).sum()) == 1424
    assert {t.category for t in targets.values()} == {"Car", "Pedestrian"}
    labelled = sum(1 for t in dataset.tracklets if 0 in t.frames)
    assert len(targets) == labelled
