"""The objects of a mined tree and their split by object (data/mined.py)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from mcstn.data.mined import split_by_object, track_objects
from mcstn.errors import DataError


def tracklet(track_id: int, scene: int = 0):
    return SimpleNamespace(track_id=track_id, scene=scene, id=f"{scene}-{track_id}")


def test_track_objects_reads_mined_json(tmp_path):
    (tmp_path / "mined.json").write_text(json.dumps({"track_objects": {"0": 0, "1": 0, "2": 1}}))
    assert track_objects(tmp_path) == {0: 0, 1: 0, 2: 1}


def test_track_objects_errors_name_what_to_do(tmp_path):
    with pytest.raises(DataError, match="mcstn mine"):
        track_objects(tmp_path)
    (tmp_path / "mined.json").write_text(json.dumps({"objects": []}))
    with pytest.raises(DataError, match="run `mcstn mine` again"):
        track_objects(tmp_path)
    (tmp_path / "mined.json").write_text("{not json")
    with pytest.raises(DataError, match="unreadable"):
        track_objects(tmp_path)


def test_split_keeps_every_run_of_an_object_on_one_side():
    # 10 objects, object k seen in runs (tracks) 2k and 2k + 1
    objects = {t: t // 2 for t in range(20)}
    tracklets = [tracklet(t) for t in range(20)]
    for seed in range(5):
        train, val = split_by_object(tracklets, objects, 0.3, seed)
        assert len(train) + len(val) == 20
        held = {objects[t.track_id] for t in val}
        assert held.isdisjoint({objects[t.track_id] for t in train})
        assert len(held) == 3  # 30 % of 10 objects
        assert [t.track_id for t in train] == sorted(t.track_id for t in train)
    first = split_by_object(tracklets, objects, 0.3, 0)
    assert split_by_object(tracklets, objects, 0.3, 0) == first  # a function of the seed
    assert any(split_by_object(tracklets, objects, 0.3, s)[1] != first[1] for s in range(1, 5))


def test_split_holds_at_least_one_out_and_keeps_one_in():
    objects = {0: 0, 1: 1}
    train, val = split_by_object([tracklet(0), tracklet(1)], objects, 0.01)
    assert len(train) == len(val) == 1
    train, val = split_by_object([tracklet(0), tracklet(1)], objects, 0.99)
    assert len(train) == len(val) == 1
    assert split_by_object([tracklet(0)], {0: 0}, 0.0) == ([tracklet(0)], [])
    with pytest.raises(DataError, match="at least 2"):
        split_by_object([tracklet(0), tracklet(1)], {0: 0, 1: 0}, 0.3)
    with pytest.raises(DataError, match="not in mined.json"):
        split_by_object([tracklet(5)], {0: 0}, 0.3)
