"""Per-category and methods-comparison tables of evaluation results."""

from __future__ import annotations

import pytest

from mcstn.evaluation.results import MEAN, EvaluationResult
from mcstn.evaluation.tables.comparison import format_comparison_table


def test_table_contains_the_numbers(car_and_pedestrian):
    r = car_and_pedestrian(notes=["class mapping: car -> Car"])
    text = r.table(title="KITTI test", method_name="MCSTN")
    assert "KITTI test" in text and "MCSTN" in text and "class mapping" in text
    for cat in ("Car", "Pedestrian", MEAN):
        line = next(ln for ln in text.splitlines() if ln.startswith(cat))
        cells = [c.strip() for c in line.split("|")]
        assert cells == [
            cat,
            str(r.num_frames(cat)),
            f"{r.success(cat):.1f}",
            f"{r.precision(cat):.1f}",
        ]
    assert text.splitlines()[1].split("|")[0].strip() == "Category"


def test_comparison_table(make_tracklet, boxes, car_and_pedestrian):
    a = car_and_pedestrian()
    b = EvaluationResult([make_tracklet("car0", "Car", boxes["Car"], 31, shift=(0.4, 0.1, 0.0))])
    text = format_comparison_table({"MCSTN": a, "V2B": b}, title="KITTI")
    lines = text.splitlines()
    assert lines[0] == "KITTI"
    assert "Car (31)" in lines[1] and "Pedestrian (11)*" in lines[1] and "Mean (42)*" in lines[1]
    mcstn = next(ln for ln in lines if ln.startswith("MCSTN"))
    v2b = next(ln for ln in lines if ln.startswith("V2B"))
    assert f"{a.success('Car'):.1f} / {a.precision('Car'):.1f}" in mcstn
    assert f"{a.success(MEAN):.1f} / {a.precision(MEAN):.1f}" in mcstn
    assert f"{b.success('Car'):.1f} / {b.precision('Car'):.1f}" in v2b
    assert "frame counts differ" in text
    same = format_comparison_table({"A": a, "B": a}, categories=["Car"])
    assert "*" not in same and "Pedestrian" not in same and "Mean (42)" in same
    with pytest.raises(ValueError):
        format_comparison_table({})
