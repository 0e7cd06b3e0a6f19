"""``mcstn data stats``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mcstn.cli.main import main
from mcstn.data.nuscenes import NuScenesTracking


def test_stats_prints_test_counts(kitti_shared_root, capsys):
    rc = main(
        [
            "data",
            "stats",
            "--dataset",
            "kitti",
            "--root",
            str(kitti_shared_root),
            "--split",
            "test",
            "--category",
            "all",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines()[2:]}
    assert rows["Car"][1] == "6424" and rows["Pedestrian"][1] == "6088"
    assert rows["Van"][1] == "1248" and rows["Cyclist"][1] == "308"


def test_stats_json_one_class(kitti_shared_root, capsys):
    rc = main(
        [
            "data",
            "stats",
            "--root",
            str(kitti_shared_root),
            "--split",
            "test",
            "--category",
            "Car",
            "--json",
            "--legacy-calibration",
        ]
    )
    payload = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert payload["classes"] == {
        "Car": {"tracklets": payload["classes"]["Car"]["tracklets"], "frames": 6424}
    }
    assert payload["scenes"] == [19, 20]


def test_stats_bad_root_is_clean_error(tmp_path, capsys):
    rc = main(["data", "stats", "--root", str(tmp_path), "--split", "test"])
    assert rc == 1
    assert "label_02" in capsys.readouterr().err


@pytest.fixture(scope="module")
def synthetic_layouts(tmp_path_factory):
    """A tiny synthetic world (mcstn synth) in the KITTI, nuScenes and Waymo-SOT layouts,
    with the converter's summaries (known counts)."""
    from mcstn.simulator.layouts import convert_world

    base = tmp_path_factory.mktemp("layouts")
    argv = ["synth", "--out", str(base / "kitti"), "--scenes", "2", "--frames", "6"]
    assert main([*argv, "--beams", "16", "--azimuth-columns", "256", "--quiet"]) == 0
    nus = convert_world(base / "kitti", base / "nus", format="nuscenes")
    waymo = convert_world(base / "kitti", base / "waymo", format="waymo-sot")
    return base, nus, waymo


def _table(out: str) -> dict[str, dict[str, int]]:
    lines = out.strip().splitlines()
    columns = lines[1].split()[1:]
    return {line.split()[0]: dict(zip(columns, map(int, line.split()[1:]))) for line in lines[2:]}


def test_stats_nuscenes_counts_every_instance_and_key_frame(synthetic_layouts, capsys):
    base, summary, _ = synthetic_layouts
    argv = ["data", "stats", "--dataset", "nuscenes", "--root", str(base / "nus")]
    assert main([*argv, "--split", "all"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("nuscenes split all (2 scenes: scene-0000, scene-0001)")
    table = _table(out)
    reader = NuScenesTracking(base / "nus", split="all", category="all")
    assert {k: v for k, v in table.items() if k != "total"} == reader.stats()
    # every instance is of a tracked class (Car, Pedestrian, Van -> car, pedestrian, truck);
    # those whose first box holds no point are left out, as in evaluation
    skipped = len(reader.skipped_empty)
    assert table["total"]["tracklets"] + skipped == summary["instances"]
    assert table["total"]["scored_frames"] <= summary["annotations"]
    split_file = ["--split-file", summary["split_file"], "--json"]
    assert main([*argv, "--split", "val", *split_file]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["scenes"] == ["scene-0001"] and payload["dataset"] == "nuscenes"
    val = sum(row["tracklets"] for row in payload["classes"].values())
    assert 0 < val < summary["instances"]


def test_stats_waymo_sot_counts_per_difficulty(synthetic_layouts, capsys):
    base, _, summary = synthetic_layouts
    assert main(["data", "stats", "--dataset", "waymo-sot", "--root", str(base / "waymo")]) == 0
    table = _table(capsys.readouterr().out)
    for category, per_difficulty in summary["bench"].items():
        assert table[category]["tracklets"] == sum(per_difficulty.values())
        row = table[category]
        assert row["easy"] + row["medium"] + row["hard"] == row["frames"]
    argv = ["data", "stats", "--dataset", "waymo", "--root", str(base / "waymo"), "--json"]
    assert main([*argv, "--split", "hard", "--category", "vehicle"]) == 0
    payload = json.loads(capsys.readouterr().out)
    hard = payload["classes"]["vehicle"]
    assert hard["tracklets"] == summary["bench"]["vehicle"]["hard"]
    assert set(hard) == {"tracklets", "frames", "hard"}


def test_stats_kitti_layout_of_the_same_world(synthetic_layouts, capsys):
    base, _, _ = synthetic_layouts
    argv = ["data", "stats", "--root", str(base / "kitti"), "--split", "all", "--json"]
    assert main(argv) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["scenes"] == [0, 1]
    assert all(row["frames"] >= row["tracklets"] for row in payload["classes"].values())


def test_stats_nuscenes_without_split_lists_says_how(synthetic_layouts, capsys):
    base, _, _ = synthetic_layouts
    rc = main(["data", "stats", "--dataset", "nuscenes", "--root", str(base / "nus")])
    assert rc == 1
    assert "--split-file" in capsys.readouterr().err


def test_stats_on_a_tree_without_the_default_split_suggests_split_all(
    synthetic_layouts, tmp_path, capsys
):
    """A one-scene tree (scene 0000): the default split (train, scenes 0-16) lacks scene 1."""
    import shutil

    base, _, _ = synthetic_layouts
    one = tmp_path / "one"
    shutil.copytree(base / "kitti", one)
    (one / "label_02" / "0001.txt").unlink()
    assert main(["data", "stats", "--root", str(one)]) == 1
    err = capsys.readouterr().err
    assert "holds scenes 0" in err and "--split all" in err
    assert main(["data", "stats", "--root", str(one), "--split", "all"]) == 0


# ---------------------------------------------------------------------- data first-boxes


@pytest.fixture(scope="module")
def small_world(tmp_path_factory):
    """One synthetic scene of 6 frames with the full sensor (cars and pedestrians)."""
    root = tmp_path_factory.mktemp("first_world") / "world"
    argv = ["synth", "--out", str(root), "--frames", "6", "--seed", "4"]
    assert main([*argv, "--classes", "Car,Pedestrian", "--quiet"]) == 0
    return root


def test_first_boxes_are_the_readers_and_track_follows_them(small_world, tmp_path, capsys):
    from mcstn.cli.track_targets import read_boxes_csv
    from mcstn.data.kitti import KittiTracking
    from mcstn.data.track_files import read_tracks

    first = tmp_path / "first.csv"
    argv = ["data", "first-boxes", "--root", str(small_world), "--split", "0", "--frame", "0"]
    assert main([*argv, "--category", "Car,Pedestrian", "--out", str(first)]) == 0
    printed = capsys.readouterr().out
    reader = KittiTracking(small_world, split=[0], category="Car,Pedestrian")
    labelled = {t.track_id: t for t in reader.tracklets if 0 in t.frames}
    assert f"wrote {len(labelled)} first boxes of kitti scene 0, frame 0" in printed
    assert f"--scans {small_world / 'velodyne' / '0000'} --boxes {first}" in printed
    targets = read_boxes_csv(first)
    assert {t.track_id for t in targets} == set(labelled)
    for t in targets:
        np.testing.assert_allclose(t.box, labelled[t.track_id].boxes[0], atol=1e-6)
        assert t.category == labelled[t.track_id].category
    # --min-points leaves out the boxes mcstn track would refuse; the rest are tracked
    kept = tmp_path / "kept.csv"
    assert main([*argv, "--min-points", "20", "--out", str(kept)]) == 0
    kept_ids = {t.track_id for t in read_boxes_csv(kept)}
    assert kept_ids and kept_ids <= set(labelled)
    out = tmp_path / "tracks.json"
    scans = small_world / "velodyne" / "0000"
    assert main(["track", "--scans", str(scans), "--boxes", str(kept), "--out", str(out)]) == 0
    series = read_tracks(out)
    assert {int(s.track_id) for s in series} == kept_ids
    for s in series:
        truth = labelled[int(s.track_id)]
        for index, frame in enumerate(truth.frames):
            row = s.row_at(frame)
            error = np.linalg.norm(np.asarray(row["box"][:3]) - truth.boxes[index, :3])
            assert error < 0.5, f"track {s.track_id} frame {frame}: {error:.2f} m off"


def test_first_boxes_of_the_nuscenes_and_waymo_layouts(synthetic_layouts, tmp_path, capsys):
    from mcstn.cli.track_targets import read_boxes_csv

    base, _, _ = synthetic_layouts
    nus = tmp_path / "nus.csv"
    argv = ["data", "first-boxes", "--dataset", "nuscenes", "--root", str(base / "nus")]
    assert main([*argv, "--scene", "scene-0001", "--category", "car", "--out", str(nus)]) == 0
    assert "scene scene-0001, frame 0" in capsys.readouterr().out
    header = nus.read_text().splitlines()[0]
    assert header == "track_id,class,x,y,z,w,l,h,yaw,label_id"  # instance tokens kept
    assert {t.category for t in read_boxes_csv(nus)} == {"Car"}  # track's class name
    waymo = tmp_path / "waymo.csv"
    argv = ["data", "first-boxes", "--dataset", "waymo", "--root", str(base / "waymo")]
    assert main([*argv, "--category", "pedestrian", "--out", str(waymo)]) == 1
    assert "--scene" in capsys.readouterr().err  # two segments: name one
    segment = json.loads(
        (base / "waymo" / "benchmark" / "validation" / "vehicle" / "bench_list.json").read_text()
    )[0]["segment_name"]
    argv = [*argv, "--scene", segment, "--category", "vehicle", "--out", str(waymo)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "no shipped weights for vehicle: mcstn track --checkpoint vehicle=NAME" in printed
    assert len(read_boxes_csv(waymo)) >= 1


def test_first_boxes_mistakes_are_clean_errors(synthetic_layouts, tmp_path, capsys):
    base, _, _ = synthetic_layouts
    argv = ["data", "first-boxes", "--root", str(base / "kitti"), "--out", str(tmp_path / "f")]
    assert main(argv) == 1  # --split all (the default) holds scenes 0 and 1
    assert "--scene 0 (KITTI: also --split 0)" in capsys.readouterr().err
    assert main([*argv, "--split", "1", "--frame", "40"]) == 1
    assert "frame 40 of scene 1 holds no labelled object" in capsys.readouterr().err
    assert main([*argv, "--split", "1", "--min-points", "100000"]) == 1
    assert "lower --min-points" in capsys.readouterr().err
    assert not (tmp_path / "f").exists()
