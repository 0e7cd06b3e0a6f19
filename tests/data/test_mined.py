"""The objects of a mined tree and their split by object (data/mined.py)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from mcstn.data.mined import observed_lengths, split_by_object, track_objects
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


def test_observed_lengths_read_each_objects_length_before_completion(tmp_path):
    objects = [
        {"index": 0, "observed_length_width": [3.6, 1.7]},
        {"index": 1, "observed_length_width": [2.4, 0.9]},
    ]
    (tmp_path / "mined.json").write_text(json.dumps({"objects": objects}))
    assert observed_lengths(tmp_path) == {0: 3.6, 1: 2.4}
    (tmp_path / "mined.json").write_text(json.dumps({"objects": [{"index": 0}]}))
    with pytest.raises(DataError, match="observed_length_width"):
        observed_lengths(tmp_path)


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


def test_held_out_tree_moves_each_object_by_one_draw(tmp_path, repo_script):
    """scripts/held_out_tree.py --move: the held-out objects' boxes, each object's moved by
    its own draw along its length and width, sizes, heights and yaws kept."""

    import numpy as np

    from mcstn.data.calibration import KittiCalibration
    from mcstn.data.kitti import KittiTracking
    from mcstn.data.labels import label_from_box, write_labels
    from mcstn.geometry.boxes import boxes_to_box_frame

    held_out_tree = repo_script("held_out_tree")
    tree = tmp_path / "mined"
    calib = KittiCalibration.default()
    objects = {0: 0, 1: 0, 2: 1, 3: 2, 4: 3}  # track 0 and 1: two runs of object 0
    rows = []
    for tid in objects:
        box = np.array([8.0 + 3 * tid, 2.0 - tid, -1.0, 1.8, 4.2, 1.5, 0.4 * tid])
        frames = range(0, 3) if tid != 1 else range(5, 8)
        rows += [label_from_box(box, calib, f, tid, "Car") for f in frames]
    write_labels(tree / "label_02" / "0000.txt", sorted(rows, key=lambda r: r.frame))
    calib.write(tree / "calib" / "0000.txt", spelling="tracking")
    (tree / "velodyne" / "0000").mkdir(parents=True)
    (tree / "mined.json").write_text(json.dumps({"track_objects": objects}))
    args = ["--val-objects", "0.5", "--seed", "1"]
    assert held_out_tree.main([str(tree), str(tmp_path / "plain"), *args]) == 0
    assert held_out_tree.main([str(tree), str(tmp_path / "moved"), *args, "--move", "0.3"]) == 0
    plain = KittiTracking(tmp_path / "plain", split="all", category="Car").tracklets
    moved = KittiTracking(tmp_path / "moved", split="all", category="Car").tracklets
    assert [t.track_id for t in plain] == [t.track_id for t in moved] and len(plain) >= 2
    shifts = {}
    for a, b in zip(plain, moved, strict=True):
        np.testing.assert_allclose(b.boxes[:, 2:], a.boxes[:, 2:], atol=1e-6)
        local = np.array([boxes_to_box_frame(y, x)[:2] for x, y in zip(a.boxes, b.boxes)])
        np.testing.assert_allclose(local, local[:1].repeat(len(local), 0), atol=1e-6)
        assert np.all(np.abs(local) <= 0.3 + 1e-6) and np.abs(local).max() > 0
        shifts.setdefault(objects[int(a.track_id)], []).append(local[0])
    for runs in shifts.values():  # one draw per object, whichever run
        np.testing.assert_allclose(runs, runs[:1] * len(runs), atol=1e-6)
    assert len({tuple(np.round(r[0], 6)) for r in shifts.values()}) == len(shifts)
    assert held_out_tree.main([str(tree), str(tmp_path / "lifted"), *args, "--move-z", "0.2"]) == 0
    lifted = KittiTracking(tmp_path / "lifted", split="all", category="Car").tracklets
    rises = {}
    for a, b in zip(plain, lifted, strict=True):
        rise = b.boxes[:, 2] - a.boxes[:, 2]  # m, one rise for every box of an object
        np.testing.assert_allclose(np.delete(b.boxes, 2, 1), np.delete(a.boxes, 2, 1), atol=1e-6)
        np.testing.assert_allclose(rise, rise[0], atol=1e-6)
        assert 0 < abs(rise[0]) <= 0.2 + 1e-6
        rises.setdefault(objects[int(a.track_id)], []).append(rise[0])
    for runs in rises.values():
        np.testing.assert_allclose(runs, runs[0], atol=1e-6)
