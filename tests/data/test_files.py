"""Small dataset files read with the project's error types."""

from __future__ import annotations

import pytest

from mcstn.data.files import read_json_list, read_text
from mcstn.errors import DataError, LabelError


def test_read_json_list_round_trip_and_errors(tmp_path):
    good = tmp_path / "list.json"
    good.write_text('[{"a": 1}, 2]')
    assert read_json_list(good, "benchmark list") == [{"a": 1}, 2]
    with pytest.raises(DataError, match=r"missing\.json: benchmark list not found"):
        read_json_list(tmp_path / "missing.json", "benchmark list")
    broken = tmp_path / "broken.json"
    broken.write_text('[{"a": 1}, ')
    with pytest.raises(DataError, match="cannot read nuScenes table"):
        read_json_list(broken, "nuScenes table")
    mapping = tmp_path / "mapping.json"
    mapping.write_text('{"a": 1}')
    with pytest.raises(DataError, match="a nuScenes table must be a JSON list"):
        read_json_list(mapping, "nuScenes table")


def test_read_text_error_type_and_name(tmp_path):
    path = tmp_path / "label.txt"
    path.write_bytes(b"\xff\xfe bad utf-8")
    with pytest.raises(LabelError, match="cannot read label file"):
        read_text(path, LabelError, "label file")
