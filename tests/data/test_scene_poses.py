"""Each scan's sensor pose of a KITTI tracking tree (data.poses): from the tree's poses file,
estimated by KISS-ICP from the scans, or none."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.data import scene_poses
from mcstn.data.kitti import KittiTracking
from mcstn.data.poses import planar_poses, transform_points, write_poses
from mcstn.data.scans import write_bin
from mcstn.data.scene_poses import ScenePoses, scene_scan_files
from mcstn.errors import DataError

from .test_kitti import _write_tree
from .test_poses import _corridor


def drive(frames: int) -> np.ndarray:
    steps = np.arange(frames, dtype=float)
    return planar_poses(np.column_stack([0.8 * steps, 0.1 * steps, 0 * steps, 0.01 * steps]))


def test_the_tree_s_poses_file_gives_each_frame_its_pose(tmp_path):
    _write_tree(tmp_path, scenes=(0, 1), frames=4)
    truth = drive(4)
    write_poses(tmp_path / "poses" / "0000.txt", truth)
    for source in ("file", "auto"):
        tree = KittiTracking(tmp_path, split="all", category="Car", poses=source)
        tracklet = next(t for t in tree.tracklets if t.scene == 0)
        np.testing.assert_allclose(tree.scan_pose(tracklet, 2), truth[2], atol=1e-8)
        assert tree.poses.estimated == set()
    # scene 1 has no poses file: none from the file, none where none is asked for
    files_only = KittiTracking(tmp_path, split="all", category="Car", poses="file")
    assert files_only.scan_pose(next(t for t in files_only.tracklets if t.scene == 1), 0) is None
    never = KittiTracking(tmp_path, split="all", category="Car", poses="none")
    assert never.scan_pose(never.tracklets[0], 0) is None
    with pytest.raises(DataError, match="data.poses"):
        ScenePoses(tmp_path, "guess")
    write_poses(tmp_path / "poses" / "0000.txt", truth[:3])  # frame 3 has no line
    with pytest.raises(DataError, match="3 poses for scans up to frame 3"):
        ScenePoses(tmp_path, "file").pose(0, 0)


def test_without_kiss_icp_auto_gives_no_pose(tmp_path, monkeypatch):
    _write_tree(tmp_path, frames=3)
    monkeypatch.setattr(scene_poses, "kiss_icp_installed", lambda: False)
    assert ScenePoses(tmp_path, "auto").pose(0, 1) is None


def test_kiss_icp_estimates_a_scene_and_skips_an_unreadable_scan(tmp_path):
    pytest.importorskip("kiss_icp")
    rng = np.random.default_rng(0)
    poles = [  # clutter at irregular places, so that 1 m voxels pin the motion along the road
        np.column_stack(
            [
                x + rng.uniform(0, 0.3, 600),
                y + rng.uniform(0, 0.3, 600),
                rng.uniform(-1.7, 1.5, 600),
            ]
        )
        for x, y in zip(rng.uniform(-20, 50, 30), rng.uniform(-7, 7, 30))
    ]
    world, truth = np.concatenate([_corridor(rng), *poles]), drive(8)
    for frame, pose in enumerate(truth):
        local = transform_points(np.linalg.inv(pose), world)
        keep = (np.hypot(local[:, 0], local[:, 1]) < 40) & (rng.random(len(local)) < 0.7)
        points = np.column_stack([local[keep], np.zeros(int(keep.sum()))]).astype(np.float32)
        write_bin(tmp_path / "velodyne" / "0000" / f"{frame:06d}.bin", points)
    broken = tmp_path / "velodyne" / "0000" / "000005.bin"
    broken.write_bytes(broken.read_bytes()[:-3])  # truncated: no pose, the others keep theirs
    assert [frame for frame, _ in scene_scan_files(tmp_path, 0)] == list(range(8))
    poses = ScenePoses(tmp_path, "auto")  # no poses file: estimated
    assert poses.pose(0, 5) is None
    for frame in (0, 3, 7):
        np.testing.assert_allclose(poses.pose(0, frame)[:3, 3], truth[frame][:3, 3], atol=0.15)
    assert poses.estimated == {0}
