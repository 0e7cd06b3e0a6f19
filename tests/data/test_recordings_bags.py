"""ROS 1 and ROS 2 bags (rosbags' writers) read back by :func:`open_scans`: exact points,
header stamps, and errors that list the bag's PointCloud2 topics."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.data.recordings import open_scans
from mcstn.errors import ScanError

from .recording_files import make_cloud, scan_points, write_bag

pytest.importorskip("rosbags")

VERSIONS = ["ros1", "sqlite3", "mcap"]
STAMPS = [(1_700_000_000, 0), (1_700_000_000, 100_000_000), (1_700_000_000, 600_000_000)]


def _bag(tmp_path, rng, version, **cloud_layout):
    clouds = [scan_points(rng, 50 + 10 * i) for i in range(3)]
    path = tmp_path / ("drive.bag" if version == "ros1" else "drive")
    write_bag(path, [make_cloud(c, **cloud_layout) for c in clouds], STAMPS, version=version)
    return path, clouds


@pytest.mark.parametrize("version", VERSIONS)
def test_bag_scans_are_the_written_points(tmp_path, rng, version):
    path, clouds = _bag(tmp_path, rng, version)
    scans = open_scans(path)  # the only PointCloud2 topic
    assert scans.topic == "/points" and len(scans) == 3
    assert scans.kind == ("ROS 1 bag" if version == "ros1" else "ROS 2 bag")
    for read, points in zip(scans, clouds):
        np.testing.assert_array_equal(read, points)
    np.testing.assert_array_equal(scans[1], clouds[1])  # random access
    assert scans.has_timestamps
    np.testing.assert_allclose(scans.timestamps, [s + n * 1e-9 for s, n in STAMPS], atol=1e-6)
    assert scans.names == ["drive.bag#0", "drive.bag#1", "drive.bag#2"] or version != "ros1"


@pytest.mark.parametrize("version", ["ros1", "mcap"])
def test_bag_organised_big_endian_clouds(tmp_path, rng, version):
    path, clouds = _bag(tmp_path, rng, version, height=10, row_padding=3, bigendian=True)
    for read, points in zip(open_scans(path, topic="/points"), clouds):
        np.testing.assert_array_equal(read, points)


def test_a_lone_db3_file_reads_too(tmp_path, rng):
    path, clouds = _bag(tmp_path, rng, "sqlite3")
    (db3,) = path.glob("*.db3")
    np.testing.assert_array_equal(open_scans(db3)[2], clouds[2])


@pytest.mark.parametrize("version", VERSIONS)
def test_missing_or_wrong_topic_lists_the_pointcloud2_topics(tmp_path, rng, version):
    path, _ = _bag(tmp_path, rng, version)
    with pytest.raises(ScanError, match="no topic '/velodyne'; its PointCloud2 topics: /points"):
        open_scans(path, topic="/velodyne")
    with pytest.raises(ScanError, match="/status holds .*String, not sensor_msgs/PointCloud2.*"):
        open_scans(path, topic="/status")


def test_a_bag_without_pointcloud2_topic_says_so(tmp_path, rng):
    path = write_bag(tmp_path / "empty.bag", [], [], topic=None, extra_topic="/status")
    with pytest.raises(
        ScanError,
        match=r"no sensor_msgs/PointCloud2 topic \(topics: /status \(std_msgs/msg/String\)\)",
    ):
        open_scans(path)


def test_a_topic_without_messages_says_so(tmp_path):
    path = write_bag(tmp_path / "quiet.bag", [], [], topic="/points", extra_topic=None)
    with pytest.raises(ScanError, match="topic /points holds no messages"):
        open_scans(path)


def test_several_pointcloud2_topics_need_topic(tmp_path, rng):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS1_NOETIC)
    with Writer(tmp_path / "two.bag") as writer:
        for topic in ("/front", "/rear"):
            writer.add_connection(topic, "sensor_msgs/msg/PointCloud2", typestore=typestore)
    with pytest.raises(ScanError, match=r"several PointCloud2 topics \(/front, /rear\).*--topic"):
        open_scans(tmp_path / "two.bag")


def test_a_corrupt_bag_is_a_scan_error(tmp_path):
    (tmp_path / "bad.bag").write_bytes(b"#ROSBAG V2.0\n" + bytes(range(256)) * 4)
    with pytest.raises(ScanError, match="bad.bag: cannot read the bag"):
        open_scans(tmp_path / "bad.bag")
