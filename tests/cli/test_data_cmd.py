"""``mcstn data stats``."""

from __future__ import annotations

import json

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
