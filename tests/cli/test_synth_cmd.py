"""``mcstn synth`` options that do not go together are refused before anything is written."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.cli.main import build_parser, main


@pytest.mark.parametrize("sensor", ["vlp32c", "random"])
def test_beams_with_a_sensor_model_is_refused(tmp_path, capsys, sensor):
    out = tmp_path / "world"
    assert main(["synth", "--out", str(out), "--sensor", sensor, "--beams", "16"]) == 1
    err = capsys.readouterr().err
    assert "--beams cannot be combined with --sensor" in err and sensor in err
    assert not out.exists()


def test_synth_help_says_beams_and_sensor_exclude_each_other(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["synth", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "not with --sensor" in text and "not with --beams" in text


@pytest.mark.parametrize("value", ["0.1", "a,b", "0.2,0.1", "-1,0"])
def test_a_malformed_road_below_is_refused_with_its_flag_named(tmp_path, capsys, value):
    rc = main(["synth", "--out", str(tmp_path / "w"), "--frames", "2", "--road-below", value])
    assert rc != 0
    assert "--road-below" in capsys.readouterr().err
    assert not (tmp_path / "w" / "velodyne").exists()


def test_parking_rows_and_road_below_reach_the_generated_world(tmp_path):
    """The flags change the world (more parked cars), the defaults do not."""
    base = ["synth", "--scenes", "1", "--frames", "5", "--azimuth-columns", "512", "--quiet"]
    base += ["--classes", "Car", "--label-view", "all"]
    assert main(base + ["--out", str(tmp_path / "a")]) == 0
    assert main(base + ["--out", str(tmp_path / "b"), "--road-below", "0.02,0.1"]) == 0
    assert main(base + ["--out", str(tmp_path / "c"), "--parking", "rows"]) == 0
    labels = {k: (tmp_path / k / "label_02" / "0000.txt").read_text() for k in "abc"}
    assert labels["a"] == labels["b"]
    assert len(labels["c"].splitlines()) > len(labels["a"].splitlines())


@pytest.mark.parametrize("value", ["1", "0,1", "3,2"])
def test_a_bad_ego_speed_is_refused_with_its_flag_named(tmp_path, capsys, value):
    rc = main(["synth", "--out", str(tmp_path / "w"), "--frames", "2", "--ego-speed", value])
    assert rc != 0
    assert "--ego-speed" in capsys.readouterr().err
    assert not (tmp_path / "w" / "velodyne").exists()


@pytest.mark.parametrize(
    ("flag", "value"), [("--through-traffic", "-1"), ("--passing-speed", "50")]
)
def test_bad_traffic_settings_are_refused_with_their_flag_named(tmp_path, capsys, flag, value):
    rc = main(["synth", "--out", str(tmp_path / "w"), "--frames", "2", flag, value])
    assert rc != 0
    assert flag in capsys.readouterr().err
    assert not (tmp_path / "w" / "velodyne").exists()


def test_label_range_and_max_range_reach_the_far_world(tmp_path):
    """A longer label range labels far objects the default leaves out; the near labels and
    the scans within the default range stay the same (the same draws)."""
    from mcstn.data.labels import read_labels

    base = ["synth", "--scenes", "1", "--frames", "3", "--azimuth-columns", "256", "--quiet"]
    base += ["--classes", "Car", "--label-view", "all", "--sensor", "random", "--seed", "17"]
    assert main(base + ["--out", str(tmp_path / "near")]) == 0
    far = ["--max-range", "200", "--label-range", "150"]
    assert main(base + ["--out", str(tmp_path / "far")] + far) == 0
    near_labels = read_labels(tmp_path / "near" / "label_02" / "0000.txt")
    far_labels = read_labels(tmp_path / "far" / "label_02" / "0000.txt")

    def distance(label):  # camera frame: x right, z forward (m)
        return float(np.hypot(label.location[0], label.location[2]))

    assert max(map(distance, near_labels)) <= 60.0 + 1e-6
    assert max(map(distance, far_labels)) > 60.0
    assert max(map(distance, far_labels)) <= 150.0 + 1e-6
    key = lambda lb: (lb.frame, tuple(np.round(lb.location, 3)))  # noqa: E731
    assert {key(lb) for lb in near_labels} <= {key(lb) for lb in far_labels}


@pytest.mark.parametrize("flag", ["--max-range", "--label-range"])
def test_a_range_that_is_not_positive_is_refused(tmp_path, capsys, flag):
    rc = main(["synth", "--out", str(tmp_path / "w"), "--frames", "2", flag, "0"])
    assert rc != 0
    assert flag in capsys.readouterr().err
    assert not (tmp_path / "w" / "velodyne").exists()
