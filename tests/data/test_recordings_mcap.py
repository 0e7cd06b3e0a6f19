"""MCAP files (mcap-ros2's writer) read back by :func:`open_scans`."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.data.recordings import open_scans
from mcstn.errors import ScanError

from .recording_files import make_cloud, scan_points, write_mcap

pytest.importorskip("mcap")
pytest.importorskip("mcap_ros2")

STAMPS = [(100, 0), (100, 500_000_000), (101, 500_000_000)]


@pytest.mark.parametrize("layout", [{}, {"height": 5, "row_padding": 2, "xyz_type": "f8"}])
def test_mcap_scans_are_the_written_points(tmp_path, rng, layout):
    clouds = [scan_points(rng, 40) for _ in STAMPS]
    path = write_mcap(tmp_path / "drive.mcap", [make_cloud(c, **layout) for c in clouds], STAMPS)
    scans = open_scans(path)
    assert scans.kind == "MCAP file" and scans.topic == "/points" and len(scans) == 3
    for read, points in zip(scans, clouds):
        np.testing.assert_array_equal(read, points)
    np.testing.assert_array_equal(scans[2], clouds[2])
    np.testing.assert_allclose(scans.timestamps, [100.0, 100.5, 101.5])
    assert scans.names == ["drive.mcap#0", "drive.mcap#1", "drive.mcap#2"]


def test_mcap_topic_errors_list_the_pointcloud2_topics(tmp_path, rng):
    path = write_mcap(tmp_path / "d.mcap", [make_cloud(scan_points(rng, 5))], STAMPS[:1])
    with pytest.raises(ScanError, match="no topic '/lidar'; its PointCloud2 topics: /points"):
        open_scans(path, topic="/lidar")
    with pytest.raises(ScanError, match="/status holds std_msgs/msg/String, not"):
        open_scans(path, topic="/status")


def test_a_truncated_mcap_is_a_scan_error(tmp_path, rng):
    path = write_mcap(tmp_path / "d.mcap", [make_cloud(scan_points(rng, 5))], STAMPS[:1])
    path.write_bytes(path.read_bytes()[:40])
    with pytest.raises(ScanError, match="d.mcap"):
        open_scans(path)
