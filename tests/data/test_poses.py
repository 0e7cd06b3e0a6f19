"""KITTI odometry poses files: round trip, clear errors, estimation by KISS-ICP (optional)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from mcstn.data.poses import (
    estimate_poses,
    path_length,
    planar_poses,
    read_poses,
    relative_to_first,
    transform_points,
    write_poses,
    yaw_of,
)
from mcstn.errors import DataError


def _poses(n: int = 5) -> np.ndarray:
    xyz_yaw = np.column_stack(
        [np.arange(n) * 0.7, np.arange(n) * 0.1, np.zeros(n), 0.05 * np.arange(n)]
    )
    return relative_to_first(planar_poses(xyz_yaw))


def test_round_trip(tmp_path):
    poses = _poses()
    write_poses(tmp_path / "p.txt", poses)
    back = read_poses(tmp_path / "p.txt", n_scans=5)
    assert back.shape == (5, 4, 4)
    np.testing.assert_allclose(back, poses, atol=1e-8)
    np.testing.assert_allclose(back[0], np.eye(4), atol=1e-12)
    lines = (tmp_path / "p.txt").read_text().splitlines()
    assert len(lines) == 5 and all(len(line.split()) == 12 for line in lines)


def test_meaning_scan_i_into_scan_0():
    poses = _poses(3)
    # a world point seen from scan 2 lands where scan 0 sees it
    world = planar_poses(np.array([[0.0, 0, 0, 0], [0.7, 0.1, 0, 0.05], [1.4, 0.2, 0, 0.1]]))
    p_world = np.array([[10.0, 3.0, -1.0]])
    p_2 = transform_points(np.linalg.inv(world[2]), p_world)
    p_0 = transform_points(np.linalg.inv(world[0]), p_world)
    np.testing.assert_allclose(transform_points(poses[2], p_2), p_0, atol=1e-9)
    assert path_length(poses) == pytest.approx(2 * np.hypot(0.7, 0.1))
    assert yaw_of(poses[2]) == pytest.approx(0.1)


@pytest.mark.parametrize(
    "text, match",
    [
        ("1 0 0 0 0 1 0 0 0 0 1\n", r"p\.txt:1: expected 12 numbers .* got 11"),
        ("1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 nan 0 1 0 0 0 0 1 0\n", r"p\.txt:2: non-finite"),
        ("1 0 0 0 0 1 0 0 0 0 1 x\n", r"p\.txt:1: not a number"),
        ("2 0 0 0 0 1 0 0 0 0 1 0\n", r"p\.txt:1: the 3x3 part is not a rotation"),
        ("\n", r"no poses"),
    ],
)
def test_bad_files_name_file_and_line(tmp_path, text, match):
    (tmp_path / "p.txt").write_text(text)
    with pytest.raises(DataError, match=match):
        read_poses(tmp_path / "p.txt")


def test_count_must_match_the_scans(tmp_path):
    write_poses(tmp_path / "p.txt", _poses(4))
    with pytest.raises(DataError, match=r"4 poses for 5 scans"):
        read_poses(tmp_path / "p.txt", n_scans=5)
    with pytest.raises(DataError, match="not found"):
        read_poses(tmp_path / "missing.txt")


def test_write_rejects_bad_arrays(tmp_path):
    with pytest.raises(DataError, match="shape"):
        write_poses(tmp_path / "p.txt", np.zeros((3, 3)))
    bad = _poses(2)
    bad[1, 0, 3] = np.inf
    with pytest.raises(DataError, match="non-finite"):
        write_poses(tmp_path / "p.txt", bad)


def test_estimation_without_kiss_icp_names_the_package(monkeypatch):
    monkeypatch.setitem(sys.modules, "kiss_icp", None)
    monkeypatch.setitem(sys.modules, "kiss_icp.config", None)
    monkeypatch.setitem(sys.modules, "kiss_icp.kiss_icp", None)
    with pytest.raises(DataError, match=r"pip install kiss-icp"):
        estimate_poses([np.zeros((10, 3))])


def _corridor(rng) -> np.ndarray:
    """World points: a ground plane, two walls with pillars and a few boxes (metres)."""
    parts = [
        np.column_stack(
            [rng.uniform(-30, 60, 40000), rng.uniform(-8, 8, 40000), np.full(40000, -1.7)]
        )
    ]
    for y in (-8.0, 8.0):
        parts.append(
            np.column_stack(
                [rng.uniform(-30, 60, 20000), np.full(20000, y), rng.uniform(-1.7, 3, 20000)]
            )
        )
    for x in np.arange(-25, 60, 7.0):
        n = 800
        parts.append(
            np.column_stack(
                [x + rng.uniform(0, 0.5, n), 5 + rng.uniform(0, 0.5, n), rng.uniform(-1.7, 2, n)]
            )
        )
        parts.append(
            np.column_stack(
                [x + 3 + rng.uniform(0, 1, n), -4 + rng.uniform(0, 1, n), rng.uniform(-1.7, 0, n)]
            )
        )
    return np.concatenate(parts)


def test_kiss_icp_recovers_a_straight_drive():
    pytest.importorskip("kiss_icp")
    rng = np.random.default_rng(0)
    world = _corridor(rng)
    truth = planar_poses(
        np.column_stack([np.arange(8) * 0.8, np.zeros(8), np.zeros(8), np.zeros(8)])
    )
    scans = []
    for pose in truth:
        local = transform_points(np.linalg.inv(pose), world)
        keep = (np.hypot(local[:, 0], local[:, 1]) < 40) & (rng.random(len(local)) < 0.7)
        scans.append(local[keep] + rng.normal(0, 0.01, (int(keep.sum()), 3)))
    poses = estimate_poses(scans, voxel_size=0.5)
    assert poses.shape == (8, 4, 4)
    np.testing.assert_allclose(poses[:, :3, 3], truth[:, :3, 3], atol=0.1)
