"""``mcstn data stats``."""

from __future__ import annotations

import json

from mcstn.cli.main import main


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
