"""Static-object mining on a hand-built posed sequence with known answers."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from mcstn.cli.main import main
from mcstn.data.kitti import KittiTracking
from mcstn.data.poses import write_poses
from mcstn.data.scans import write_bin
from mcstn.geometry.boxes import boxes_to_box_frame
from mcstn.mining import (
    MiningError,
    MiningSettings,
    accumulate,
    fit_yaw,
    height_above_ground,
    match_objects,
    mine,
    tracklets,
)
from mcstn.mining.clusters import connected_components, split_cluster
from mcstn.mining.figure import mining_figure
from mcstn.mining.fit import ShapeLimits, slice_bounds, top_height
from mcstn.mining.score import yaw_error_deg
from mcstn.mining.stillness import probe_points, range_image, seen_through
from mcstn.mining.tree import write_tree

from .conftest import SENSOR_HEIGHT


def test_ground_heights_on_a_tilted_road():
    rng = np.random.default_rng(1)
    xy = rng.uniform(-20, 20, (20000, 2))
    road = np.column_stack([xy, -1.7 + 0.02 * xy[:, 0]])
    box = np.column_stack(
        [rng.uniform(4, 8, 500), rng.uniform(2, 4, 500), rng.uniform(-1.2, 0.0, 500)]
    )
    h = height_above_ground(np.concatenate([road, box]))
    assert np.abs(h[: len(road)]).max() < 0.12
    np.testing.assert_allclose(h[len(road) :], box[:, 2] + 1.7 - 0.02 * box[:, 0], atol=0.12)


def test_connected_components_known_answer():
    mask = np.zeros((5, 6), bool)
    mask[0, :2] = mask[1, 1] = True  # one L
    mask[3:, 3:] = True  # one square
    mask[0, 5] = True  # a single cell
    labels = connected_components(mask)
    assert labels[~mask].tolist() == [-1] * int((~mask).sum())
    assert len(np.unique(labels[mask])) == 3
    assert labels[0, 0] == labels[1, 1] and labels[3, 3] == labels[4, 5] != labels[0, 5]


def test_split_at_the_gap_between_bumpers_and_yaw_of_a_rectangle():
    rng = np.random.default_rng(2)
    a = np.column_stack([rng.uniform(0, 4.2, 2000), rng.uniform(0, 1.7, 2000)])
    b = a + [4.6, 0.0]  # 0.4 m gap
    yaw = np.deg2rad(20.0)
    rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    xy = np.concatenate([a, b]) @ rot.T
    assert abs(np.rad2deg(fit_yaw(a @ rot.T)) - 20.0) < 0.5
    parts = split_cluster(xy, fit_yaw)
    assert sorted(len(p) for p in parts) == [2000, 2000]
    assert yaw_error_deg(np.pi + 0.1, 0.1) == pytest.approx(0.0, abs=1e-9)


def test_trunk_beside_a_car_and_crown_above_it_do_not_grow_its_box():
    rng = np.random.default_rng(3)
    car = np.column_stack([rng.uniform(0, 4.0, 4000), rng.uniform(0, 1.7, 4000)])
    trunk = np.column_stack([rng.normal(2.0, 0.1, 800), rng.normal(1.9, 0.1, 800)])
    xy = np.concatenate([car, trunk])
    lo, hi = slice_bounds(xy[:, 0], xy[:, 1])
    assert abs(lo[0]) < 0.1 and abs(hi[0] - 1.7) < 0.1  # the trunk sticks out 0.3 m
    assert abs(np.rad2deg(fit_yaw(xy, robust=True)) % 90) < 1.0
    body = rng.uniform(0.3, 1.5, 4000)
    crown = rng.uniform(2.0, 3.4, 3000)
    crown_xy = rng.uniform([0, 0], [4.0, 1.7], (3000, 2))
    top = top_height(np.concatenate([car, crown_xy]), np.concatenate([body, crown]))
    assert 1.4 < top < 1.6


def test_stillness_sees_through_a_box_left_empty(sequence):
    images = np.stack([range_image(scan) for scan in sequence.scans])
    for car in sequence.cars:
        ground = car[2] - car[5] / 2
        free, blocked = seen_through(probe_points(car, ground), sequence.poses, images)
        assert np.all(free <= 0.5 * (free + blocked)) and free.sum() < 0.1 * blocked.sum()
    ground = sequence.stopper[2] - sequence.stopper[5] / 2
    free, blocked = seen_through(probe_points(sequence.stopper, ground), sequence.poses, images)
    empty = free > 0.5 * (free + blocked)
    assert empty[:8].sum() >= 4 and not empty[8:].any(), (free, blocked)


def test_mines_the_parked_cars_and_nothing_else(sequence):
    acc = accumulate(sequence.scans, sequence.poses)
    result = mine(acc, MiningSettings(min_scans=5))
    mined = np.array([o.box for o in result.objects])
    score = match_objects(mined, sequence.cars)
    assert score["precision"] == 1.0 and score["recall"] == 1.0, result.rejected
    assert score["centre_error_max"] < 0.15 and score["yaw_error_max"] < 3.0
    # the car that drives in and stops for the second half is not a parked car
    assert np.hypot(*(mined[:, :2] - sequence.stopper[:2]).T).min() > 2.0
    for i, j in score["pairs"]:
        local = boxes_to_box_frame(mined[i], sequence.cars[j])
        assert abs(local[2]) < 0.12  # bottom at the road, top at the roof
    assert result.alignment > 0.9
    assert {o.cls for o in result.objects} == {"Car"}


def test_boxes_start_at_the_road_or_bottom_gap_above_it(sequence):
    """KITTI's convention by default (design §4.11): the hand-built cars stand on the road
    (1.73 m below the sensor in scan 0's frame); ``ShapeLimits.bottom_gap`` lifts the bottom
    and keeps the top."""
    acc = accumulate(sequence.scans, sequence.poses)
    boxes = {}
    for gap in (0.0, 0.05):
        limits = dataclasses.replace(ShapeLimits(), bottom_gap=gap)
        result = mine(acc, MiningSettings(min_scans=5, limits=limits))
        boxes[gap] = np.array([o.box for o in result.objects])
    bottom = boxes[0.0][:, 2] - boxes[0.0][:, 5] / 2
    np.testing.assert_allclose(bottom, -SENSOR_HEIGHT, atol=0.03)
    np.testing.assert_allclose(boxes[0.05][:, 5], boxes[0.0][:, 5] - 0.05, atol=1e-6)
    np.testing.assert_allclose(boxes[0.05][:, 2], boxes[0.0][:, 2] + 0.025, atol=1e-6)


def test_range_bias_is_the_error_towards_the_sensor_path():
    truth = np.array([[10.0, 0.0, 0.0, 1.8, 4.0, 1.5, 0.0], [0.0, 8.0, 0.0, 1.8, 4.0, 1.5, 1.0]])
    mined = truth.copy()
    mined[0, :2] += (-0.2, 0.3)  # 0.2 m nearer the path (x = 0), 0.3 m along it
    mined[1, :2] += (0.1, 0.1)  # 0.1 m farther (the path's nearest point is (0, 0))
    path = np.c_[np.zeros(11), np.linspace(-5, 5, 11)]  # the sensor drives along y
    path[:, 1] = np.clip(path[:, 1], -5, 0)  # ... and stops at (0, 0)
    score = match_objects(mined, truth, sensor_path=path)
    assert score["range_bias"] == pytest.approx((0.2 - 0.1) / 2)
    assert np.isnan(match_objects(mined, truth)["range_bias"])


def test_tracklets_follow_the_box_into_each_scan(sequence):
    acc = accumulate(sequence.scans, sequence.poses)
    settings = MiningSettings(min_scans=5)
    result = mine(acc, settings)
    rows = tracklets(result, sequence.poses, settings)
    assert {r[1] for r in rows} == set(range(len(result.objects)))
    for frame, track, _, box, index in rows[:40]:
        obj = result.objects[index]
        assert index == track  # every object is one run here
        assert obj.counts[frame] >= settings.min_points
        back = sequence.poses[frame][:3, :3] @ box[:3] + sequence.poses[frame][:3, 3]
        np.testing.assert_allclose(back, obj.box[:3], atol=1e-9)


def test_refuses_unaligned_poses_and_too_few_objects(sequence):
    still = np.tile(np.eye(4), (len(sequence.scans), 1, 1))
    with pytest.raises(MiningError, match="do not align"):
        mine(accumulate(sequence.scans, still), MiningSettings(min_scans=5))
    acc = accumulate(sequence.scans, sequence.poses)
    with pytest.raises(MiningError, match=r"found 3 still cars or vans \(at least 5 wanted\)"):
        mine(acc, MiningSettings(min_scans=5, min_objects=5))


def test_tree_reads_back_and_figure(tmp_path, sequence):
    acc = accumulate(sequence.scans, sequence.poses)
    settings = MiningSettings(min_scans=5)
    result = mine(acc, settings)
    scan_dir = tmp_path / "scans"
    paths = []
    for i, scan in enumerate(sequence.scans):
        paths.append(scan_dir / f"{i:06d}.bin")
        write_bin(paths[-1], scan)
    summary = write_tree(
        tmp_path / "tree", paths, sequence.poses, result, settings, scan_files="link"
    )
    ds = KittiTracking(tmp_path / "tree", split="all", category="all")
    assert len(ds.tracklets) == len(result.objects) == len(summary["objects"])
    rows = tracklets(result, sequence.poses, settings)
    by_key = {(t, f): b for f, t, _, b, _ in rows}
    objects = {str(t): o for _, t, _, _, o in rows}
    assert summary["track_objects"] == objects
    for tracklet in ds.tracklets:
        for frame, box in zip(tracklet.frames, tracklet.boxes):
            np.testing.assert_allclose(box[:6], by_key[(tracklet.track_id, frame)][:6], atol=1e-4)
    assert ds.load_scan(0, 3).shape == (len(sequence.scans[3]), 4)
    assert (
        json.loads((tmp_path / "tree" / "mined.json").read_text())["objects"][0]["class"] == "Car"
    )
    png = mining_figure(acc, result, tmp_path / "m.png", show_rejected=True)
    assert png.stat().st_size > 10_000


def test_cli_mine_then_data_stats(tmp_path, sequence, capsys):
    scan_dir = tmp_path / "scans"
    for i, scan in enumerate(sequence.scans):
        write_bin(scan_dir / f"{i:06d}.bin", scan)
    write_poses(tmp_path / "poses.txt", sequence.poses)
    out = tmp_path / "tree"
    rc = main(
        [
            "mine",
            "--scans",
            str(scan_dir),
            "--poses",
            str(tmp_path / "poses.txt"),
            "--out",
            str(out),
            "--min-scans",
            "5",
            "--quiet",
        ]
    )
    assert rc == 0
    assert "mined 3 still vehicles" in capsys.readouterr().out
    assert (out / "mining.png").is_file() and (out / "poses" / "0000.txt").is_file()
    assert main(["data", "stats", "--root", str(out), "--split", "all", "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["classes"]["Car"]["tracklets"] == 3
    write_poses(tmp_path / "short.txt", sequence.poses[:4])
    rc = main(
        [
            "mine",
            "--scans",
            str(scan_dir),
            "--poses",
            str(tmp_path / "short.txt"),
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 1
    assert "4 poses for 15 scans" in capsys.readouterr().err
    base = ["mine", "--scans", str(scan_dir), "--poses", str(tmp_path / "poses.txt")]
    rc = main(
        [
            *base,
            "--out",
            str(tmp_path / "gap"),
            "--min-scans",
            "5",
            "--bottom-gap",
            "0.05",
            "--quiet",
        ]
    )
    assert rc == 0
    capsys.readouterr()
    lifted = KittiTracking(tmp_path / "gap", split="all", category="all").tracklets
    kept = KittiTracking(out, split="all", category="all").tracklets
    for a, b in zip(lifted, kept):  # the same objects, their bottoms 0.05 m higher
        np.testing.assert_allclose(
            a.boxes[:, 2] - a.boxes[:, 5] / 2 - 0.05, b.boxes[:, 2] - b.boxes[:, 5] / 2, atol=1e-3
        )
    assert main([*base, "--out", str(tmp_path / "bad"), "--bottom-gap", "0.5", "--quiet"]) == 1
    assert "--bottom-gap must lie in [-0.3, 0.3] m" in capsys.readouterr().err


def test_a_short_box_grows_away_from_the_end_the_sensor_saw():
    """The rear 2.5 m of a car seen from behind: the box keeps the rear face and grows to the
    3.8 m prior forwards; seen from beside, about the observed middle."""
    from mcstn.mining.fit import fit_footprint

    rng = np.random.default_rng(0)
    # the car's rear 2.5 m (x in [-1.9, 0.6]) and its two sides, 1.7 m wide, yaw 0
    x = rng.uniform(-1.9, 0.6, 3000)
    y = np.where(rng.random(3000) < 0.5, -0.85, 0.85) + rng.normal(0, 0.01, 3000)
    back = np.c_[np.full(800, -1.9), rng.uniform(-0.85, 0.85, 800)]
    xy = np.concatenate([np.c_[x, y], back])
    limits = ShapeLimits()
    behind = fit_footprint(xy, np.array([-12.0, 0.0]), limits).box
    beside = fit_footprint(xy, np.array([-0.65, -9.0]), limits).box
    assert behind[4] == pytest.approx(3.8) and beside[4] == pytest.approx(3.8)
    rear = -1.9 - limits.face_margin
    assert behind[0] - 1.9 == pytest.approx(rear, abs=0.03)  # rear face kept, grown forwards
    assert beside[0] == pytest.approx(-0.65, abs=0.03)  # about the observed middle
