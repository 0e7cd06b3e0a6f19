"""scripts/error_parts.py: Success with one part of each box made right, on frames whose
errors are known."""

import csv

import numpy as np
import pytest


@pytest.fixture(scope="module")
def error_parts(repo_script):
    return repo_script("error_parts")


def write_frames(path, predicted, truth):
    fields = [f"pred_{k}" for k in "x y z w l h yaw".split()]
    fields += [f"gt_{k}" for k in "x y z w l h yaw".split()]
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["tracklet_id", *fields])
        for p, t in zip(predicted, truth, strict=True):
            writer.writerow(["0-0", *p, *t])


def test_a_height_error_alone_is_what_the_z_column_mends(error_parts, tmp_path):
    truth = np.array([[5.0, 1.0, -0.9, 1.8, 4.0, 1.5, 0.3]] * 6)
    predicted = truth.copy()
    predicted[:, 2] += 0.3  # every box 0.3 m too high: IoU (1.5 - 0.3) / (1.5 + 0.3)
    write_frames(tmp_path / "frames.csv", predicted, truth)
    row = error_parts.parts_table(*error_parts.read_frames(tmp_path))
    assert row["z right"] == pytest.approx(100.0)
    assert row["xy right"] == pytest.approx(row["success"]) == pytest.approx(row["yaw right"])
    iou = 1.2 / 1.8
    assert row["success"] == pytest.approx(100 * iou, abs=2.0)  # the curve's 21 thresholds
    assert row["dz m"] == pytest.approx(0.3) and row["|dxy| m"] == pytest.approx(0.0)


def test_a_turn_by_half_a_turn_is_no_yaw_error(error_parts, tmp_path):
    truth = np.array([[5.0, 1.0, -0.9, 1.8, 4.0, 1.5, 0.3]] * 3)
    predicted = truth.copy()
    predicted[:, 6] += np.pi + np.radians(10)
    predicted[:, 0] += 0.2
    write_frames(tmp_path / "frames.csv", predicted, truth)
    row = error_parts.parts_table(*error_parts.read_frames(tmp_path / "frames.csv"))
    assert row["|dyaw| deg"] == pytest.approx(10.0)
    assert row["z right"] == pytest.approx(row["success"])  # the height was right already
    assert 100.0 > row["yaw right"] > row["success"] and 100.0 > row["xy right"] > row["success"]
    assert error_parts.main([str(tmp_path)]) == 0


def test_length_bands_split_the_frames_by_the_true_length(error_parts, tmp_path, capsys):
    lengths = np.array([3.5, 3.8, 4.1, 4.6, 5.0, 5.2])
    bands = error_parts.length_bands(lengths, [3.8, 4.2, 4.6])
    assert [label for label, _ in bands] == ["l < 3.8 m", "3.8-4.2 m", "l >= 4.6 m"]
    assert [mask.nonzero()[0].tolist() for _, mask in bands] == [[0], [1, 2], [3, 4, 5]]
    truth = np.array([[5.0, 1.0, -0.9, 1.8, length, 1.5, 0.3] for length in lengths])
    predicted = truth.copy()
    predicted[3:, 2] += 0.2  # only the long boxes too high
    write_frames(tmp_path / "frames.csv", predicted, truth)
    assert error_parts.main([str(tmp_path), "--by-length", "3.8,4.2,4.6"]) == 0
    lines = capsys.readouterr().out.splitlines()
    long_row = next(line for line in lines if "l >= 4.6 m" in line).split("|")
    short_row = next(line for line in lines if "l < 3.8 m" in line).split("|")
    assert long_row[2].strip() == "3" and long_row[8].strip() == "+0.200"
    assert short_row[8].strip() == "+0.000"
