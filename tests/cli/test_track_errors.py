"""The errors of issue 25 item 6, each saying what to do: checkpoints, --out, --scans, --box,
--set on track, and the commands that list what exists (model weights, --split help)."""

from __future__ import annotations

import json

import pytest

from mcstn.cli.main import main

from .track_scenes import CAR, box_arg, tiny_checkpoint, two_object_scans, write_scan_folder


@pytest.fixture
def folder(tmp_path, rng):
    path = tmp_path / "scans"
    write_scan_folder(path, two_object_scans(rng, 3))
    return path


def _track(folder, *extra) -> int:
    return main(["track", "--scans", str(folder), f"--box={box_arg(CAR)}", *map(str, extra)])


def test_unknown_checkpoint_name_lists_the_shipped_ones(tmp_path, folder, capsys):
    assert _track(folder, "--checkpoint", "synthetic-cat", "--out", tmp_path / "o.json") == 1
    err = capsys.readouterr().err
    assert "synthetic-cat: no such file or shipped model" in err
    assert "synthetic-car, synthetic-pedestrian (mcstn model weights lists them)" in err


def test_model_weights_lists_the_shipped_names(capsys):
    assert main(["model", "weights"]) == 0
    out = capsys.readouterr().out
    assert "synthetic-car " in out and "synthetic-pedestrian " in out and "Pedestrian" in out


def test_a_foreign_checkpoint_file_is_a_one_line_error(tmp_path, folder, capsys):
    (tmp_path / "cfg.yaml").write_text("model:\n  name: mcstn\n")
    assert _track(folder, "--checkpoint", tmp_path / "cfg.yaml", "--out", tmp_path / "o.json") == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "cfg.yaml: not a checkpoint (a text file)" in err


def test_out_never_overwrites_one_output_with_another(tmp_path, folder, capsys):
    ckpt = tiny_checkpoint(tmp_path / "t.pt")
    assert _track(folder, "--checkpoint", ckpt, "--out", tmp_path / "run" / "b.csv") == 0
    assert "-> " + str(tmp_path / "run" / "b.json") in capsys.readouterr().out
    assert json.loads((tmp_path / "run" / "b.json").read_text())["tracks"][0]["frames"]
    assert (tmp_path / "run" / "b.csv").read_text().startswith("track_id,class,")
    argv = ["--checkpoint", ckpt, "--out", tmp_path / "c.json", "--rerun", tmp_path / "c.csv"]
    assert _track(folder, *argv) == 1
    assert "would overwrite the track output" in capsys.readouterr().err


def test_a_file_as_scans_says_it_is_not_a_folder_or_recording(tmp_path, capsys):
    (tmp_path / "scans.txt").write_text("x")
    ckpt = tiny_checkpoint(tmp_path / "t.pt")
    argv = ["--checkpoint", ckpt, "--out", tmp_path / "o.json"]
    assert _track(tmp_path / "scans.txt", *argv) == 1
    err = capsys.readouterr().err
    assert "is a file but not a recording" in err and "a ROS 1 .bag" in err


def test_a_box_of_spaces_shows_the_expected_form(tmp_path, folder, capsys):
    argv = ["track", "--scans", str(folder), "--box", "1 2 3 4 5 6 7", "--method", "previous"]
    assert main([*argv, "--out", str(tmp_path / "o.json")]) == 1
    err = capsys.readouterr().err
    assert "7 comma-separated numbers x,y,z,w,l,h,yaw" in err
    assert "--box 1,2,3,4,5,6,7" in err


def test_track_takes_tracker_overrides_as_the_readme_shows(tmp_path, folder, capsys):
    ckpt = tiny_checkpoint(tmp_path / "t.pt")
    argv = ["--checkpoint", ckpt, "--out", tmp_path / "o.json"]
    assert _track(folder, *argv, "--set", "tracker.network_only=true") == 0
    fallback = "tracker.empty_search.fallback=constant_velocity"
    assert (
        _track(folder, *argv, "--set", "tracker.empty_search.enabled=true", "--set", fallback) == 0
    )
    assert _track(folder, *argv, "--set", "tracker.empty_search.fallback=sometimes") == 1
    assert "empty_search.fallback" in capsys.readouterr().err
    assert _track(folder, *argv, "--set", "tracker.on_no_points=keep") == 1  # the old spelling
    assert "use tracker.empty_search" in capsys.readouterr().err
    assert _track(folder, *argv, "--set", "model.num_heads=2") == 1
    assert "model.num_heads: the network has" in capsys.readouterr().err


def test_box_without_a_checkpoint_takes_the_class_weights(tmp_path, folder, capsys):
    assert _track(folder, "--out", tmp_path / "car.json") == 0  # synthetic-car
    (track,) = json.loads((tmp_path / "car.json").read_text())["tracks"]
    assert track["class"] == "Car" and len(track["frames"]) == 3
    config = (tmp_path / "car.config.yaml").read_text()
    assert "min_score: 0.59" in config  # synthetic-car's lost threshold (own-data.md)
    assert _track(folder, "--class", "pedestrian", "--out", tmp_path / "ped.json") == 1
    assert "is 4 m long" in capsys.readouterr().err  # a car-sized box as a pedestrian
    argv = ["--class", "Pedestrian", "--force", "--out", tmp_path / "ped.json"]
    assert _track(folder, *argv) == 0
    assert json.loads((tmp_path / "ped.json").read_text())["tracks"][0]["class"] == "Pedestrian"
    assert "min_score: 0.45" in (tmp_path / "ped.config.yaml").read_text()
    assert _track(folder, "--class", "Truck", "--out", tmp_path / "t.json") == 1
    assert "no shipped weights for class 'Truck'" in capsys.readouterr().err


@pytest.mark.parametrize("command", [["eval"], ["data", "stats"]])
def test_split_help_shows_the_scene_syntax(command, capsys):
    with pytest.raises(SystemExit):
        main([*command, "--help"])
    assert "19-20" in capsys.readouterr().out
