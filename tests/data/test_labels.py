"""KITTI label files: real counts, label -> box -> label round trip, writer, bad lines."""

from __future__ import annotations

import collections

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mcstn.data.calibration import KittiCalibration
from mcstn.data.labels import (
    KittiLabel,
    label_from_box,
    labels_to_boxes,
    read_labels,
    write_labels,
)
from mcstn.errors import LabelError, MCSTNError

GOOD = (
    "0 0 Van 0 0 -1.793451 296.744956 161.752147 455.226042 292.372804 "
    "2.000000 1.823255 4.433886 -4.552284 1.858523 13.410495 -2.115488"
)


def test_real_frame_counts(kitti_shared_root):
    def count(scenes):
        c = collections.Counter()
        for s in scenes:
            c.update(lb.type for lb in read_labels(kitti_shared_root / "label_02" / f"{s:04d}.txt"))
        return c

    test = count(range(19, 21))
    assert (test["Car"], test["Pedestrian"], test["Van"], test["Cyclist"]) == (
        6424,
        6088,
        1248,
        308,
    )
    train = count(range(17))
    assert (train["Car"], train["Pedestrian"], train["Van"], train["Cyclist"]) == (
        19522,
        4600,
        1994,
        1529,
    )
    assert "DontCare" not in test


def test_dontcare_kept_on_request(kitti_shared_root):
    path = kitti_shared_root / "label_02" / "0000.txt"
    kept = read_labels(path, keep_dontcare=True)
    assert any(lb.type == "DontCare" for lb in kept)
    assert len(kept) > len(read_labels(path))


def test_real_label_box_label_round_trip(kitti_shared_root, tmp_path):
    for scene in (0, 1, 19):
        labels = read_labels(kitti_shared_root / "label_02" / f"{scene:04d}.txt")
        cal = KittiCalibration.read(kitti_shared_root / "calib" / f"{scene:04d}.txt")
        for legacy in (False, True):
            boxes = labels_to_boxes(labels, cal, legacy=legacy)
            loc, dims, ry = cal.boxes_to_labels(boxes, legacy=legacy)
            np.testing.assert_allclose(loc, [lb.location for lb in labels], atol=1e-6)
            np.testing.assert_allclose(dims, [lb.dimensions for lb in labels], atol=1e-6)
            dry = (ry - np.array([lb.rotation_y for lb in labels]) + np.pi) % (2 * np.pi) - np.pi
            np.testing.assert_allclose(dry, 0, atol=1e-6)
        # write -> read gives the same boxes
        write_labels(tmp_path / "l.txt", labels)
        back = read_labels(tmp_path / "l.txt")
        assert [(b.frame, b.track_id, b.type) for b in back] == [
            (a.frame, a.track_id, a.type) for a in labels
        ]
        np.testing.assert_allclose(
            labels_to_boxes(back, cal), labels_to_boxes(labels, cal), atol=1e-6
        )


def test_label_from_box_round_trip(rng, tmp_path):
    cal = KittiCalibration.default()
    boxes = np.column_stack(
        [
            rng.uniform(5, 40, 20),
            rng.uniform(-10, 10, 20),
            rng.uniform(-1.5, 0, 20),
            rng.uniform(0.5, 2, 20),
            rng.uniform(0.5, 5, 20),
            rng.uniform(1, 2, 20),
            rng.uniform(-np.pi, np.pi, 20),
        ]
    )
    labels = [
        label_from_box(b, cal, frame=i, track_id=3, type="Car", score=0.5)
        for i, b in enumerate(boxes)
    ]
    write_labels(tmp_path / "l.txt", labels)
    back = read_labels(tmp_path / "l.txt")
    assert all(lb.score == 0.5 for lb in back)
    np.testing.assert_allclose(labels_to_boxes(back, cal), boxes, atol=1e-6)
    for lb in back:
        left, top, right, bottom = lb.bbox
        assert 0 <= left <= right <= 1241 and 0 <= top <= bottom <= 374


def test_rotation_outside_pi_is_normalised(tmp_path):
    line = GOOD.rsplit(" ", 1)[0] + " 4.0"
    (tmp_path / "l.txt").write_text(line + "\n")
    (label,) = read_labels(tmp_path / "l.txt")
    assert label.rotation_y == pytest.approx(4.0 - 2 * np.pi)


def test_good_line_fields(tmp_path):
    (tmp_path / "l.txt").write_text("\n" + GOOD + " 0.9\n\n")
    (label,) = read_labels(tmp_path / "l.txt")
    assert isinstance(label, KittiLabel)
    assert (label.frame, label.track_id, label.type, label.occluded) == (0, 0, "Van", 0)
    assert label.dimensions == (2.0, 1.823255, 4.433886)
    assert label.location == (-4.552284, 1.858523, 13.410495)
    assert label.score == pytest.approx(0.9)


def _with(field: int, value: str) -> str:
    tokens = GOOD.split()
    tokens[field] = value
    return " ".join(tokens)


@pytest.mark.parametrize(
    "bad, match",
    [
        (GOOD + " 1 2", "expected 17 or 18 columns, got 19"),
        (" ".join(GOOD.split()[:16]), "got 16"),
        (_with(13, "abc"), "non-numeric"),
        (_with(0, "1.5"), "non-numeric"),
        (_with(2, "Spaceship"), "unknown class 'Spaceship'"),
        (_with(10, "-2.0"), "must be positive"),
        (_with(12, "0"), "must be positive"),
        (_with(15, "inf"), "non-finite"),
    ],
)
def test_bad_lines_name_file_and_line(tmp_path, bad, match):
    path = tmp_path / "labels.txt"
    path.write_text(GOOD + "\n" + GOOD.replace("0 0 Van", "1 0 Van", 1) + "\n" + bad + "\n")
    with pytest.raises(LabelError, match=match) as info:
        read_labels(path)
    assert "labels.txt:3:" in str(info.value)


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(LabelError, match="not found"):
        read_labels(tmp_path / "none.txt")
    (tmp_path / "bin.txt").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(LabelError, match="bin.txt"):
        read_labels(tmp_path / "bin.txt")


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.binary(max_size=400) | st.text(max_size=400).map(str.encode))
def test_random_bytes_raise_only_project_errors(tmp_path, data):
    path = tmp_path / "fuzz.txt"
    path.write_bytes(data)
    try:
        read_labels(path)
    except MCSTNError:
        pass


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.integers(0, 16),
    st.sampled_from(["", "nan", "-inf", "1e999", "x", "-1", "0", "DontCare", "9" * 40]),
)
def test_mutated_lines_raise_only_project_errors(tmp_path, field, value):
    path = tmp_path / "fuzz.txt"
    path.write_text(_with(field, value) + "\n")
    try:
        labels = read_labels(path, keep_dontcare=True)
    except MCSTNError:
        return
    for lb in labels:
        assert -np.pi <= lb.rotation_y <= np.pi
