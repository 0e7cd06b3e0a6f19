"""``mcstn synth`` options that do not go together are refused before anything is written."""

from __future__ import annotations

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
