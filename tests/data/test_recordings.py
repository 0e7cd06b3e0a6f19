"""PointCloud2 decoding (any layout) and :func:`mcstn.data.recordings.open_scans` on folders
and on what is not a source of scans."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.data.pointcloud2 import CloudField, CloudLayout, cloud_points, is_pointcloud2
from mcstn.data.recordings import open_scans
from mcstn.data.scans import write_bin, write_pcd
from mcstn.errors import ScanError

from .recording_files import make_cloud, scan_points


def _decode(cloud):
    layout = CloudLayout(
        fields=tuple(CloudField(*f) for f in cloud.fields),
        height=cloud.height,
        width=cloud.width,
        point_step=cloud.point_step,
        row_step=cloud.row_step,
        is_bigendian=cloud.is_bigendian,
    )
    return cloud_points(layout, cloud.data)


@pytest.mark.parametrize(
    "layout",
    [
        {},
        {"padding": 0},
        {"padding": 11},  # odd point_step, unaligned intensity
        {"xyz_type": "f8"},
        {"intensity_type": "u2"},
        {"intensity_type": "u1", "bigendian": True},
        {"bigendian": True, "xyz_type": "f8"},
        {"height": 8, "row_padding": 6},  # organised, padded rows
        {"height": 4, "bigendian": True},
    ],
    ids=lambda d: ",".join(f"{k}={v}" for k, v in d.items()) or "plain",
)
def test_pointcloud2_layouts_decode_to_the_same_points(rng, layout):
    points = scan_points(rng, 64)
    if layout.get("intensity_type", "f4")[0] == "u":
        points[:, 3] = np.round(points[:, 3]) % 200
    decoded = _decode(make_cloud(points, **layout))
    assert decoded.dtype == np.float32 and decoded.shape == (64, 4)
    np.testing.assert_array_equal(decoded, points)


def test_pointcloud2_without_intensity_has_zero_intensity(rng):
    points = scan_points(rng, 10)
    decoded = _decode(make_cloud(points, intensity_type=None))
    np.testing.assert_array_equal(decoded[:, :3], points[:, :3])
    assert not decoded[:, 3].any()


def test_pointcloud2_drops_points_without_a_return(rng):
    points = scan_points(rng, 16)
    points[[2, 9], 0] = np.nan  # an organised cloud's missing returns
    decoded = _decode(make_cloud(points, height=4))
    np.testing.assert_array_equal(decoded, np.delete(points, [2, 9], axis=0))


def test_pointcloud2_errors_name_the_problem(rng):
    cloud = make_cloud(scan_points(rng, 8))
    cloud.fields = [f for f in cloud.fields if f[0] != "z"]
    with pytest.raises(ScanError, match="no field 'z' .*fields: x, y, intensity, ring"):
        _decode(cloud)
    cloud = make_cloud(scan_points(rng, 8))
    cloud.data = cloud.data[:-10]
    with pytest.raises(ScanError, match="need"):
        _decode(cloud)
    cloud = make_cloud(scan_points(rng, 8))
    cloud.fields[0] = ("x", 0, 9, 1)
    with pytest.raises(ScanError, match="unknown datatype 9"):
        _decode(cloud)
    cloud = make_cloud(scan_points(rng, 8))
    cloud.fields[1] = ("y", cloud.point_step - 2, 7, 1)
    with pytest.raises(ScanError, match="outside the point_step"):
        _decode(cloud)


def test_pointcloud2_type_names():
    assert is_pointcloud2("sensor_msgs/msg/PointCloud2")
    assert is_pointcloud2("sensor_msgs/PointCloud2")
    assert not is_pointcloud2("sensor_msgs/msg/LaserScan")


def test_open_scans_reads_a_folder(tmp_path, rng):
    clouds = [scan_points(rng, 20) for _ in range(3)]
    for i, points in enumerate(clouds):
        (write_bin if i % 2 else write_pcd)(
            tmp_path / f"{i:06d}.{'bin' if i % 2 else 'pcd'}", points
        )
    scans = open_scans(tmp_path)
    assert scans.names == ["000000.pcd", "000001.bin", "000002.pcd"]
    assert scans.timestamps == [None] * 3 and not scans.has_timestamps
    for read, points in zip(scans, clouds):
        np.testing.assert_array_equal(read, points)
    np.testing.assert_array_equal(scans[-1], clouds[2])


def test_open_scans_says_what_a_source_must_be(tmp_path, rng):
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(ScanError, match="is a file but not a recording.*folder of .bin"):
        open_scans(tmp_path / "notes.txt")
    write_bin(tmp_path / "one" / "000000.bin", scan_points(rng, 5))
    with pytest.raises(ScanError, match="one scan file; give the folder"):
        open_scans(tmp_path / "one" / "000000.bin")
    with pytest.raises(ScanError, match="not found"):
        open_scans(tmp_path / "missing")
    with pytest.raises(ScanError, match="--topic is for recordings only"):
        open_scans(tmp_path / "one", topic="/points")
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "drive.bag").write_bytes(b"")
    with pytest.raises(
        ScanError, match="no .bin.*found; it holds a recording: --scans .*drive.bag"
    ):
        open_scans(tmp_path / "empty")


def test_a_labelled_sequence_in_the_kitti_layout_reads_back(tmp_path, rng):
    from mcstn.data.kitti import KittiTracking
    from mcstn.data.kitti_writer import write_kitti_scene

    scans = [scan_points(rng, 50) for _ in range(3)]
    car = np.array([12.0, -3.0, -0.8, 1.8, 4.4, 1.6, 0.3])
    labels = [(f, 4, "Car", car + [f * 0.5, 0, 0, 0, 0, 0, 0]) for f in range(3)]
    labels.append((1, 9, "Pedestrian", np.array([5.0, 2.0, -0.9, 0.6, 0.8, 1.7, -1.0])))
    assert write_kitti_scene(tmp_path / "kitti", 2, scans, labels) == 3
    cars = KittiTracking(tmp_path / "kitti", split="2", category="Car")
    (tracklet,) = cars.tracklets
    assert tracklet.id == "2-4" and tracklet.frames == [0, 1, 2]
    np.testing.assert_allclose(tracklet.boxes, [b for _, _, _, b in labels[:3]], atol=1e-5)
    np.testing.assert_array_equal(cars.load_points(tracklet, 2), scans[2])
    people = KittiTracking(tmp_path / "kitti", split="all", category="Pedestrian")
    assert [t.frames for t in people.tracklets] == [[1]]
