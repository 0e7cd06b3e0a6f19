"""``mcstn track --poses``: the scans' sensor poses reach the hold of objects still in the
world (design §3.11) from a poses file or KISS-ICP; without them the run says so."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mcstn.cli.main import main
from mcstn.data import scene_poses
from mcstn.data.poses import planar_poses, transform_points, write_poses
from mcstn.tracking import Tracker

from .track_scenes import box_arg, tiny_checkpoint, write_scan_folder

PARKED = np.array([12.0, 3.0, -0.9, 1.7, 4.0, 1.5, 0.0])  # the first scan's frame
HOLD = "tracker.hold.enabled=true"
# a random network's boxes wander: "still" within 5 m, held exactly, so that the hold acts
WIDE = ["tracker.hold.still_m=5", "tracker.hold.hold_m=0"]


@pytest.fixture
def parked_scene(tmp_path, rng):
    """A parked car and a row of poles seen by a sensor driving 1 m a frame: scans, the poses
    file, a tiny checkpoint."""
    frames = 8
    poses = planar_poses(np.column_stack([np.arange(frames) * 1.0, np.zeros((frames, 3))]))
    car = PARKED[:3] + rng.uniform(-0.5, 0.5, (400, 3)) * PARKED[[4, 3, 5]]
    poles = np.concatenate(
        [[x, y, -1.0] + rng.uniform(-0.2, 0.2, (150, 3)) for x in range(0, 40, 4) for y in (-6, 7)]
    )
    ground = np.column_stack(
        [rng.uniform(-5, 45, 3000), rng.uniform(-10, 10, 3000), np.full(3000, -1.9)]
    )
    world = np.concatenate([car, poles, ground])
    scans = []
    for pose in poses:
        local = transform_points(np.linalg.inv(pose), world)
        scans.append(np.column_stack([local, np.zeros(len(local))]).astype(np.float32))
    write_scan_folder(tmp_path / "scans", scans)
    write_poses(tmp_path / "poses.txt", poses)
    return tmp_path / "scans", scans, poses, tiny_checkpoint(tmp_path / "tiny.pt")


def _boxes(path) -> np.ndarray:
    (track,) = json.loads(path.read_text())["tracks"]
    return np.array([frame["box"] for frame in track["frames"]])


def _library_run(ckpt, scans, poses, overrides) -> np.ndarray:
    tracker = Tracker.from_checkpoint(ckpt, overrides=overrides)
    tracker.init(scans[0], PARKED, pose=poses[0])
    boxes = [PARKED] + [tracker.track(s, pose=p).box for s, p in zip(scans[1:], poses[1:])]
    return np.array(boxes)


def test_a_poses_file_reaches_the_hold(parked_scene, tmp_path):
    folder, scans, poses, ckpt = parked_scene
    common = ["track", "--scans", str(folder), f"--box={box_arg(PARKED)}", "--checkpoint", ckpt]
    out = tmp_path / "held.json"
    sets = [arg for setting in (HOLD, *WIDE) for arg in ("--set", setting)]
    argv = [*common, "--poses", str(tmp_path / "poses.txt"), *sets, "--out", str(out)]
    assert main(list(map(str, argv))) == 0
    held = _library_run(ckpt, scans, poses, [HOLD, *WIDE])
    np.testing.assert_allclose(_boxes(out), held, atol=1e-3)  # the file keeps millimetres
    plain = tmp_path / "plain.json"
    argv = [*common, "--poses", "none", *sets, "--out", str(plain)]
    assert main(list(map(str, argv))) == 0
    unposed = _library_run(ckpt, scans, [None] * len(scans), [HOLD, *WIDE])
    np.testing.assert_allclose(_boxes(plain), unposed, atol=1e-3)
    assert np.abs(held - unposed).max() > 0.05  # the hold acted on this random network


def test_a_poses_file_of_another_length_stops_before_tracking(parked_scene, tmp_path, capsys):
    folder, _, poses, ckpt = parked_scene
    write_poses(tmp_path / "short.txt", poses[:5])
    out = tmp_path / "b.json"
    argv = ["track", "--scans", folder, f"--box={box_arg(PARKED)}", "--checkpoint", ckpt]
    assert main(list(map(str, [*argv, "--poses", tmp_path / "short.txt", "--out", out]))) == 1
    assert "5 poses for 8 scans" in capsys.readouterr().err
    assert not out.exists()


def test_without_kiss_icp_the_run_says_the_hold_is_off(parked_scene, tmp_path, monkeypatch, capsys):
    folder, _, _, ckpt = parked_scene
    monkeypatch.setattr(scene_poses, "kiss_icp_installed", lambda: False)
    argv = ["track", "--scans", folder, f"--box={box_arg(PARKED)}", "--checkpoint", ckpt]
    assert main(list(map(str, [*argv, "--set", HOLD, "--out", tmp_path / "b.json"]))) == 0
    assert "needs the scans' poses" in capsys.readouterr().err


def test_kiss_icp_estimates_the_poses_as_the_scans_come(parked_scene, tmp_path):
    pytest.importorskip("kiss_icp")
    folder, scans, poses, ckpt = parked_scene
    estimated = scene_poses.StreamPoses("estimate", len(scans))
    found = np.stack([estimated.pose(i, scan) for i, scan in enumerate(scans)])
    np.testing.assert_allclose(found[:, :3, 3], poses[:, :3, 3], atol=0.2)
    out = tmp_path / "b.json"
    argv = ["track", "--scans", folder, f"--box={box_arg(PARKED)}", "--checkpoint", ckpt]
    assert main(list(map(str, [*argv, "--poses", "estimate", "--set", HOLD, "--out", out]))) == 0
    assert len(_boxes(out)) == len(scans)
