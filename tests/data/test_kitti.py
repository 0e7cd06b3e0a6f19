"""KittiTracking on the real labels/calib and on small written trees."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.config.schema import DataConfig
from mcstn.data.calibration import KittiCalibration
from mcstn.data.kitti import KittiTracking, resolve_categories, resolve_split
from mcstn.data.labels import label_from_box, write_labels
from mcstn.data.scans import write_bin
from mcstn.data.tracklets import TrackingDataset, Tracklet
from mcstn.errors import CalibrationError, DataError, LabelError, ScanError
from mcstn.geometry.boxes import points_in_box


@pytest.mark.parametrize(
    "split, expected",
    [
        ("test", {"Car": 6424, "Pedestrian": 6088, "Van": 1248, "Cyclist": 308}),
        ("train", {"Car": 19522, "Pedestrian": 4600, "Van": 1994, "Cyclist": 1529}),
    ],
)
def test_real_frame_counts(kitti_shared_root, split, expected):
    ds = KittiTracking(kitti_shared_root, split=split, category="all")
    assert {c: s["frames"] for c, s in ds.stats().items()} == expected
    assert ds.num_frames == sum(expected.values())
    assert isinstance(ds, TrackingDataset)
    for t in ds.tracklets:
        assert t.frames == sorted(t.frames) and len(set(t.frames)) == len(t)
        assert t.boxes.shape == (len(t), 7)
        assert t.scene in (range(19, 21) if split == "test" else range(17))


def test_one_category_and_tracklet_ids(kitti_shared_root):
    ds = KittiTracking(kitti_shared_root, split=[0], category="Van")
    assert {t.category for t in ds.tracklets} == {"Van"}
    first = ds.tracklets[0]
    assert isinstance(first, Tracklet) and first.id == "0-0" and first.frames[0] == 0


@pytest.mark.parametrize(
    "legacy, expected",
    [(False, {0: 1100, 1: 870, 2: 308}), (True, {0: 1064, 1: 806, 2: 259})],
)
def test_in_box_point_counts_frame0_seq0(kitti_shared_root, legacy, expected):
    ds = KittiTracking(
        kitti_shared_root,
        split=[0],
        category=["Van", "Cyclist", "Pedestrian"],
        legacy_calibration=legacy,
    )
    by_track = {t.track_id: t for t in ds.tracklets}
    assert (by_track[0].category, by_track[1].category, by_track[2].category) == (
        "Van",
        "Cyclist",
        "Pedestrian",
    )
    for track_id, count in expected.items():
        t = by_track[track_id]
        assert t.frames[0] == 0
        pts = ds.load_points(t, 0)
        assert pts.shape == (123397, 4) and pts.dtype == np.float32
        n = int(points_in_box(pts, t.boxes[0]).sum())
        assert abs(n - count) <= 0.03 * count, (track_id, n, count)


def test_pedestrian_count_tells_conventions_apart(kitti_shared_root):
    counts = []
    for legacy in (False, True):
        ds = KittiTracking(
            kitti_shared_root, split=[0], category="Pedestrian", legacy_calibration=legacy
        )
        t = next(t for t in ds.tracklets if t.track_id == 2)
        counts.append(int(points_in_box(ds.load_points(t, 0), t.boxes[0]).sum()))
    assert counts[0] > 290 and counts[1] < 275


def test_missing_scan_error_and_flag(kitti_shared_root):
    ds = KittiTracking(kitti_shared_root, split=[0], category="Van")
    t = ds.tracklets[0]
    with pytest.raises(ScanError, match=r"0000/000001\.bin"):
        ds.load_points(t, 1)
    flagged = KittiTracking(kitti_shared_root, split=[0], category="Van", missing="flag")
    pts = flagged.load_points(flagged.tracklets[0], 1)
    assert pts.shape == (0, 4)
    assert flagged.missing_frames == {(0, 1)}


def _write_tree(root, scenes=(0,), frames=4, truncate=None):
    cal = KittiCalibration.default()
    rng = np.random.default_rng(1)
    for scene in scenes:
        cal.write(root / "calib" / f"{scene:04d}.txt", spelling="object" if scene else "tracking")
        labels = []
        for f in range(frames):
            box = np.array([10.0 + f, 2.0, -0.8, 1.8, 4.2, 1.5, 0.1 * f])
            labels.append(label_from_box(box, cal, f, 0, "Car"))
            labels.append(
                label_from_box(box + [0, -5, 0, -1.2, -3.5, 0.2, 0], cal, f, 1, "Pedestrian")
            )
            pts = rng.normal(size=(500, 4)).astype(np.float32)
            pts[:100, :3] = box[:3] + rng.uniform(-0.5, 0.5, (100, 3))
            write_bin(root / "velodyne" / f"{scene:04d}" / f"{f:06d}.bin", pts)
        write_labels(root / "label_02" / f"{scene:04d}.txt", labels[::-1])  # order must not matter
    if truncate is not None:
        path = root / "velodyne" / "0000" / f"{truncate:06d}.bin"
        path.write_bytes(path.read_bytes()[:-3])


def test_written_tree_boxes_cache_and_truncation(tmp_path):
    _write_tree(tmp_path, scenes=(0, 1), truncate=2)
    ds = KittiTracking(tmp_path, split="0,1", category="car", scan_cache_size=2)
    assert len(ds) == 2 and ds.num_frames == 8
    t = ds.tracklets[0]
    assert t.frames == [0, 1, 2, 3]
    np.testing.assert_allclose(t.boxes[:, 0], [10, 11, 12, 13], atol=1e-6)
    np.testing.assert_allclose(t.boxes[:, 6], 0.1 * np.arange(4), atol=1e-6)
    pts = ds.load_points(t, 0)
    assert points_in_box(pts, t.boxes[0]).sum() >= 100
    pts[:] = 0  # callers may modify what they get
    assert np.any(ds.load_points(t, 0) != 0)
    ds.load_points(t, 1), ds.load_points(t, 3)
    assert len(ds._scans) == 2  # bounded LRU cache
    with pytest.raises(ScanError, match=r"000002\.bin.*multiple of 16"):
        ds.load_points(t, 2)
    flagged = KittiTracking(tmp_path, split=[0], category="all", missing="flag")
    assert flagged.load_points(flagged.tracklets[0], 2).shape == (0, 4)
    assert flagged.missing_frames == {(0, 2)}
    assert flagged.stats() == {
        "Car": {"tracklets": 1, "frames": 4},
        "Pedestrian": {"tracklets": 1, "frames": 4},
        "Van": {"tracklets": 0, "frames": 0},
        "Cyclist": {"tracklets": 0, "frames": 0},
    }


def test_all_split_uses_scenes_present(tmp_path, kitti_shared_root):
    _write_tree(tmp_path, scenes=(0, 3))
    assert KittiTracking(tmp_path, split="all", category="all").scenes == [0, 3]
    assert KittiTracking(kitti_shared_root, split="all").scenes == list(range(21))


def test_from_config(tmp_path):
    _write_tree(tmp_path)
    cfg = DataConfig(root=str(tmp_path), category="Pedestrian", test_split="0", max_tracklets=5)
    ds = KittiTracking.from_config(cfg, "test")
    assert [t.category for t in ds.tracklets] == ["Pedestrian"]
    with pytest.raises(DataError):
        KittiTracking.from_config(DataConfig(dataset="waymo", root=str(tmp_path)), "test")


def test_bad_trees(tmp_path):
    with pytest.raises(DataError, match="label_02"):
        KittiTracking(tmp_path / "nothing")
    _write_tree(tmp_path)
    with pytest.raises(LabelError, match=r"0005\.txt"):
        KittiTracking(tmp_path, split=[0, 5])
    (tmp_path / "calib" / "0000.txt").unlink()
    with pytest.raises(CalibrationError, match=r"0000\.txt"):
        KittiTracking(tmp_path, split=[0])


def test_split_and_category_parsing():
    assert resolve_split("train") == list(range(17))
    assert resolve_split("val") == [17, 18]
    assert resolve_split("test") == [19, 20]
    assert resolve_split("0,3,5-7") == [0, 3, 5, 6, 7]
    assert resolve_split([20, 19]) == [19, 20]
    assert resolve_categories("all") == ("Car", "Pedestrian", "Van", "Cyclist")
    assert resolve_categories(["car", "VAN"]) == ("Car", "Van")
    for bad in ("bogus", "-1", ""):
        with pytest.raises(DataError):
            resolve_split(bad)
    with pytest.raises(DataError):
        resolve_categories("Spaceship")
