"""KITTI calibration: both spellings, round trips, bad files, label <-> box conversion."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mcstn.data.calibration import KittiCalibration
from mcstn.errors import CalibrationError, MCSTNError


def test_both_spellings_parse_to_same_object(kitti_shared_root):
    tracking = KittiCalibration.read(kitti_shared_root / "calib" / "0000.txt")
    obj = KittiCalibration.read(kitti_shared_root / "calib" / "0001.txt")
    assert "R_rect " in (kitti_shared_root / "calib" / "0000.txt").read_text()
    assert "R0_rect:" in (kitti_shared_root / "calib" / "0001.txt").read_text()
    for cal in (tracking, obj):
        assert isinstance(cal, KittiCalibration)
        assert sorted(cal.P) == ["P0", "P1", "P2", "P3"]
        assert all(p.shape == (3, 4) for p in cal.P.values())
        assert cal.R_rect.shape == (3, 3)
        assert cal.Tr_velo_cam.shape == (3, 4) and cal.Tr_imu_velo.shape == (3, 4)
    assert tracking.R_rect[0, 0] == pytest.approx(0.9999239)
    assert tracking.Tr_velo_cam[2, 3] == pytest.approx(-0.2717806)


def test_default_is_sequence_0000(kitti_shared_root):
    real = KittiCalibration.read(kitti_shared_root / "calib" / "0000.txt")
    default = KittiCalibration.default()
    np.testing.assert_array_equal(real.R_rect, default.R_rect)
    np.testing.assert_array_equal(real.Tr_velo_cam, default.Tr_velo_cam)
    np.testing.assert_array_equal(real.Tr_imu_velo, default.Tr_imu_velo)
    for key in real.P:
        np.testing.assert_array_equal(real.P[key], default.P[key])


@pytest.mark.parametrize("spelling", ["tracking", "object"])
def test_write_read_round_trip(tmp_path, spelling, rng):
    cal = KittiCalibration.default()
    cal.Tr_velo_cam[:, 3] += rng.normal(size=3) / 3.0  # values with many digits
    path = tmp_path / "calib.txt"
    cal.write(path, spelling=spelling)
    text = path.read_text()
    assert ("R0_rect:" in text) == (spelling == "object")
    assert ("Tr_velo_cam " in text) == (spelling == "tracking")
    back = KittiCalibration.read(path)
    np.testing.assert_array_equal(back.R_rect, cal.R_rect)
    np.testing.assert_array_equal(back.Tr_velo_cam, cal.Tr_velo_cam)
    np.testing.assert_array_equal(back.Tr_imu_velo, cal.Tr_imu_velo)
    for key in cal.P:
        np.testing.assert_array_equal(back.P[key], cal.P[key])


def test_point_transforms_invert(rng):
    cal = KittiCalibration.default()
    pts = rng.uniform(-50, 50, size=(100, 3))
    for legacy in (False, True):
        np.testing.assert_allclose(cal.rect_to_velo(cal.velo_to_rect(pts, legacy), legacy), pts)
    # velodyne x forward -> camera z forward; velodyne y left -> camera x right (negated)
    fwd = cal.velo_to_rect(np.array([[10.0, 0, 0]])) - cal.velo_to_rect(np.zeros((1, 3)))
    assert fwd[0, 2] == pytest.approx(10.0, abs=0.01)
    assert not np.allclose(cal.velo_to_rect(pts), cal.velo_to_rect(pts, legacy=True))


def test_labels_to_boxes_conventions():
    cal = KittiCalibration.default()
    loc = np.array([[0.0, 1.5, 10.0], [2.0, 1.6, 20.0]])
    dims = np.array([[1.5, 1.6, 4.0], [1.7, 0.6, 0.8]])  # h, w, l
    ry = np.array([0.0, np.pi / 2])
    boxes = cal.labels_to_boxes(loc, dims, ry)
    assert boxes.shape == (2, 7)
    np.testing.assert_allclose(boxes[:, 3:6], [[1.6, 4.0, 1.5], [0.6, 0.8, 1.7]])  # w, l, h
    np.testing.assert_allclose(boxes[:, 6], -ry - np.pi / 2, atol=0.02)  # yaw ~ -ry - pi/2
    centre_rect = loc - np.stack([np.zeros(2), dims[:, 0] / 2, np.zeros(2)], 1)
    np.testing.assert_allclose(boxes[:, :3], cal.rect_to_velo(centre_rect))
    assert np.all(boxes[:, 6] >= -np.pi) and np.all(boxes[:, 6] < np.pi)


@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(-40, 40),
            st.floats(-3, 3),
            st.floats(0.5, 80),
            st.floats(0.3, 5),
            st.floats(0.3, 5),
            st.floats(0.3, 15),
            st.floats(-np.pi, np.pi - 1e-9),
        ),
        min_size=1,
        max_size=8,
    ),
    st.booleans(),
)
def test_boxes_to_labels_is_exact_inverse(rows, legacy):
    cal = KittiCalibration.default()
    arr = np.array(rows)
    loc, dims, ry = arr[:, :3], arr[:, 3:6], arr[:, 6]
    boxes = cal.labels_to_boxes(loc, dims, ry, legacy=legacy)
    loc2, dims2, ry2 = cal.boxes_to_labels(boxes, legacy=legacy)
    np.testing.assert_allclose(loc2, loc, atol=1e-9)
    np.testing.assert_allclose(dims2, dims, atol=1e-12)
    dry = (ry2 - ry + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(dry, 0, atol=1e-9)
    np.testing.assert_allclose(cal.labels_to_boxes(loc2, dims2, ry2, legacy), boxes, atol=1e-9)


def _calib_text(drop: str | None = None, replace: dict[str, str] | None = None) -> str:
    lines = []
    for line in (
        "P0: 1 0 0 0 0 1 0 0 0 0 1 0",
        "P1: 1 0 0 0 0 1 0 0 0 0 1 0",
        "P2: 1 0 0 0 0 1 0 0 0 0 1 0",
        "P3: 1 0 0 0 0 1 0 0 0 0 1 0",
        "R0_rect: 1 0 0 0 1 0 0 0 1",
        "Tr_velo_to_cam: 0 -1 0 0 0 0 -1 0 1 0 0 0",
        "Tr_imu_to_velo: 1 0 0 0 0 1 0 0 0 0 1 0",
    ):
        key = line.split()[0].rstrip(":")
        if key == drop:
            continue
        lines.append(f"{key}: {replace[key]}" if replace and key in replace else line)
    return "\n".join(lines) + "\n"


def test_synthetic_file_parses(tmp_path):
    (tmp_path / "c.txt").write_text(_calib_text())
    cal = KittiCalibration.read(tmp_path / "c.txt")
    np.testing.assert_allclose(cal.velo_to_rect(np.array([[1.0, 2.0, 3.0]])), [[-2, -3, 1]])


@pytest.mark.parametrize(
    "text, match",
    [
        (_calib_text(drop="Tr_velo_to_cam"), "Tr_velo_cam/Tr_velo_to_cam"),
        (_calib_text(drop="R0_rect"), "R_rect/R0_rect"),
        (_calib_text(replace={"R0_rect": "1 0 0 0 1 0 0 0"}), "R0_rect needs 9 values"),
        (_calib_text(replace={"P2": "1 0 0 0 0 1 0 0 0 0 1 x"}), "P2 has non-numeric"),
        (_calib_text(replace={"R0_rect": "1 0 0 0 1 0 0 0 nan"}), "non-finite"),
        (_calib_text(replace={"R0_rect": "1 0 0 0 1 0 0 0 0"}), "R_rect is not invertible"),
        (_calib_text(replace={"Tr_velo_to_cam": "0 0 0 1 0 0 0 2 0 0 0 3"}), "not invertible"),
        (_calib_text() + "R_rect 1 0 0 0 1 0 0 0 1\n", "appears twice"),
    ],
)
def test_bad_files_raise_calibration_error(tmp_path, text, match):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(CalibrationError, match=match) as info:
        KittiCalibration.read(path)
    assert "bad.txt" in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(CalibrationError, match="not found"):
        KittiCalibration.read(tmp_path / "nope.txt")


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.binary(max_size=600) | st.text(max_size=600).map(str.encode))
def test_random_bytes_raise_only_project_errors(tmp_path, data):
    path = tmp_path / "fuzz.txt"
    path.write_bytes(data)
    try:
        KittiCalibration.read(path)
    except MCSTNError:
        pass


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.data())
def test_mutated_files_raise_only_project_errors(tmp_path, data):
    tokens = _calib_text().replace("\n", " \n ").split(" ")
    i = data.draw(st.integers(0, len(tokens) - 1))
    tokens[i] = data.draw(st.sampled_from(["", "nan", "1e999", "x", "0", "-0", "P0:", "\n", "::"]))
    path = tmp_path / "fuzz.txt"
    path.write_text(" ".join(tokens))
    try:
        cal = KittiCalibration.read(path)
    except MCSTNError:
        return
    assert np.all(np.isfinite(cal.rect_to_velo_matrix()))
