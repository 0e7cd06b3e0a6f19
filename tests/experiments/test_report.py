"""``mcstn report``: known tables from fixed evaluation results, next to the paper's numbers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mcstn.cli.main import main
from mcstn.config import ExperimentConfig
from mcstn.evaluation.outputs import write_evaluation
from mcstn.evaluation.results import EvaluationResult, TrackletResult
from mcstn.experiments.report import (
    Table,
    fmt_diff,
    latex_escape,
    pooled,
    read_eval_dir,
)

BOX = np.array([10.0, 2.0, -0.9, 1.7, 4.0, 1.5, 0.3])


def tracklet(tid: str, category: str, hits: int, misses: int) -> TrackletResult:
    """``hits`` frames predicted exactly (IoU 1, distance 0), then ``misses`` frames 5 m off
    (IoU 0, distance 5 m)."""
    gt = np.tile(BOX, (hits + misses, 1))
    pred = gt.copy()
    pred[hits:, 0] += 5.0
    return TrackletResult.from_boxes(tid, category, pred, gt, scene="19", track_id=tid)


def write_result(out, dataset: str, tracklets, notes=(), meta=None, split="test"):
    cfg = ExperimentConfig()
    cfg.data.dataset = dataset
    result = EvaluationResult(tracklets, meta={"dataset": dataset, "split": split, **(meta or {})})
    result.notes.extend(notes)
    write_evaluation(result, out, cfg)
    return out


def test_pooling_and_formatting_helpers():
    # Car: 3 hits + 2 misses -> Success 61.0 (IoU 0 >= 0 counts at t = 0), Precision 60.0
    car = EvaluationResult([tracklet("a", "Car", 2, 1), tracklet("b", "Car", 1, 1)])
    assert car.success("Car") == pytest.approx(61.0)
    assert car.precision("Car") == pytest.approx(60.0)
    both = car.merge(EvaluationResult([tracklet("c", "Pedestrian", 0, 2)]))
    rows = [both.summary()["categories"][c] for c in ("Car", "Pedestrian")]
    # pooled Mean = frame-weighted mean of the class rows (what report relies on)
    assert pooled(rows, "success") == pytest.approx(both.success())
    assert pooled(rows, "precision") == pytest.approx(both.precision())
    assert pooled([], "success") is None
    assert fmt_diff(44.2857, 64.6) == "-20.3"
    assert fmt_diff(64.6, 64.6) == "+0.0"
    assert fmt_diff(None, 64.6) == "–"
    assert latex_escape("a_b & 1 ± 2 − Δ → ↔ 5%") == (
        "a\\_b \\& 1 $\\pm$ 2 $-$ $\\Delta$ $\\rightarrow$ $\\leftrightarrow$ 5\\%"
    )
    with pytest.raises(ValueError, match="cells"):
        Table("t", "x", [("", ["a", "b"])], [("r", ["1"])]).text()


def test_report_reproduces_the_kitti_table(tmp_path, capsys):
    car = write_result(
        tmp_path / "car", "kitti", [tracklet("19-1", "Car", 2, 1), tracklet("19-2", "Car", 1, 1)]
    )
    ped = write_result(tmp_path / "ped", "kitti", [tracklet("19-3", "Pedestrian", 0, 2)])
    md, tex = tmp_path / "out" / "report.md", tmp_path / "report.tex"
    assert main(["report", str(car), str(ped), "--out", str(md), "--latex", str(tex)]) == 0
    dash = "–"
    expected = "\n".join(
        [
            "**KITTI — Success / Precision (paper: MCSTN (paper))**",
            "",
            "| Method | Car Frames | Car Success | Car Precision | Pedestrian Frames "
            "| Pedestrian Success | Pedestrian Precision | Van Frames | Van Success "
            "| Van Precision | Cyclist Frames | Cyclist Success | Cyclist Precision "
            "| Mean Frames | Mean Success | Mean Precision |",
            "|:---|" + "---:|" * 15,
            "| MCSTN (paper) | 6424 | 73.6 | 84.7 | 6088 | 56.8 | 83.7 | 1248 | 62.6 | 74.4 "
            "| 308 | 41.4 | 54.6 | 14068 | 64.6 | 82.7 |",
            f"| Ours | 5 | 61.0 | 60.0 | 2 | 2.5 | 0.0 | {dash} | {dash} | {dash} | {dash} "
            f"| {dash} | {dash} | 7 | 44.3 | 42.9 |",
            f"| Ours − paper | -6419 | -12.6 | -24.7 | -6086 | -54.3 | -83.7 | {dash} | {dash} "
            f"| {dash} | {dash} | {dash} | {dash} | -14061 | -20.3 | -39.8 |",
            "",
            "- IoU: exact; split: test",
            f"- Ours: {car} (Car); {ped} (Pedestrian)",
            "- Ours: Mean pools Car, Pedestrian only (the paper's Mean pools Car, Pedestrian, "
            "Van, Cyclist)",
            "",
        ]
    )
    assert md.read_text() == expected
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0] == "KITTI — Success / Precision (paper: MCSTN (paper))"
    assert lines[3].startswith("-" * 14 + "+-")
    assert [c.strip() for c in lines[6].split("|")][:4] == ["Ours", "5", "61.0", "60.0"]
    assert f"wrote {md}" in out and f"wrote {tex}" in out
    latex = tex.read_text()
    assert "\\begin{tabular}{l|ccc|ccc|ccc|ccc|ccc}" in latex
    assert "Method & \\multicolumn{3}{c|}{Car} &" in latex
    assert "\\multicolumn{3}{c}{Mean} \\\\" in latex
    assert "Ours $-$ paper & -6419 & -12.6 & -24.7 & -6086 & -54.3 & -83.7 & --" in latex
    assert "\\label{table:kitti}" in latex


def test_nuscenes_table_prints_the_class_mapping(tmp_path):
    car = write_result(
        tmp_path / "car",
        "nuscenes",
        [tracklet("s-1", "car", 3, 0)],
        notes=["class mapping: car -> KITTI-trained Car model"],
        split="val",
    )
    truck = write_result(
        tmp_path / "truck", "nuscenes", [tracklet("s-2", "truck", 2, 1)], split="val"
    )
    a = write_result(tmp_path / "a", "kitti", [tracklet("19-1", "Car", 1, 0)])
    b = write_result(tmp_path / "b", "kitti", [tracklet("19-1", "Car", 0, 1)])
    md = tmp_path / "r.md"
    assert main(["report", str(car), str(truck), f"A={a}", f"B={b}", "--out", str(md)]) == 0
    text = md.read_text()
    kitti, nus = text.split("\n\n**")
    assert "| A | 1 | 100.0 | 100.0 |" in kitti and "| B | 1 | 2.5 | 0.0 |" in kitti
    assert "| A − paper | -6423 | +26.4 | +15.3 |" in kitti
    assert nus.startswith("nuScenes — Success / Precision")
    assert "| Ours | 3 | 100.0 | 100.0 | – | – | – | 3 | 67.5 | 66.7 |" in nus
    assert "- IoU: exact; split: val" in nus
    # the eval note, and the config's mapping for the class without a note
    assert "- class mapping: car -> KITTI-trained Car model" in nus
    assert "- class mapping: truck -> KITTI-trained Van model" in nus
    # one class in two folders of the same label is ambiguous
    assert main(["report", str(a), str(b)]) == 1


def test_waymo_table_per_difficulty(tmp_path):
    tracks = [
        tracklet("seg-1", "vehicle", 4, 0),  # easy
        tracklet("seg-2", "vehicle", 2, 1),  # medium
        tracklet("seg-3", "vehicle", 0, 2),  # hard
        tracklet("seg-4", "pedestrian", 2, 0),  # easy
    ]
    levels = {"seg-1": "easy", "seg-2": "medium", "seg-3": "hard", "seg-4": "easy"}
    out = write_result(tmp_path / "w", "waymo", tracks, meta={"difficulties": levels}, split="all")
    md = tmp_path / "w.md"
    assert main(["report", str(out), "--out", str(md)]) == 0
    text = md.read_text()
    assert "| Row | Vehicle Easy | Vehicle Medium | Vehicle Hard | Vehicle Mean |" in text
    rows = {line.split(" | ")[0][2:]: line for line in text.splitlines() if line.startswith("| ")}
    assert rows["Frames: MCSTN (paper)"].startswith(
        "| Frames: MCSTN (paper) | 67832 | 61252 | 56647 | 185731 | 85280 | 82253 | 74219 | 241752"
    )
    assert rows["Frames: Ours"].startswith("| Frames: Ours | 4 | 3 | 2 | 9 | 2 | – | – | 2 |")
    # vehicle Mean pools 6 hits + 3 misses: Success 100 * (2/3 + 0.025 / 3), Precision 66.7
    assert rows["Success: Ours"].startswith("| Success: Ours | 100.0 | 67.5 | 2.5 | 67.5 | 100.0 |")
    assert rows["Success: Ours − paper"].startswith(
        "| Success: Ours − paper | +31.4 | +8.2 | -52.6 | +6.1 | +69.7 |"
    )
    assert rows["Precision: Ours"].startswith("| Precision: Ours | 100.0 | 66.7 | 0.0 | 66.7 |")
    assert "- Mean = all frames of the class pooled (frame-weighted)" in text
    assert "- class mapping: vehicle -> KITTI-trained Car model" in text
    # without difficulty lists: Mean only, said in a note
    bare = write_result(tmp_path / "bare", "waymo", tracks[:1], split="all")
    assert main(["report", str(bare), "--out", str(md)]) == 0
    text = md.read_text()
    assert "| Frames: Ours | – | – | – | 4 |" in text and "no difficulty lists found" in text


def test_report_includes_ablation_studies_and_rejects_bad_folders(tmp_path, capsys):
    study = tmp_path / "study"
    study.mkdir()
    results = {
        "study": "dense",
        "title": "Dense connection",
        "row_header": "Settings",
        "seeds": 1,
        "variants": [
            {
                "name": "dense_none",
                "label": "No dense",
                "row": "No dense",
                "column": None,
                "paper": [71.4, 82.8],
                "test": {"success": {"mean": 70.0, "std": 0.0, "n": 1},
                         "precision": {"mean": 80.0, "std": 0.0, "n": 1}},
                "val": {"success": {"mean": None}, "precision": {"mean": None}},
            }
        ],
    }  # fmt: skip
    (study / "results.json").write_text(json.dumps(results))
    assert main(["report", str(study)]) == 0
    out = capsys.readouterr().out
    assert "Dense connection — ours, test split" in out
    assert "No dense |    -1.4 |      -2.8" in out  # ours (test) - paper
    assert main(["report", str(tmp_path / "missing")]) == 1
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 1
    assert "not an evaluation folder" in capsys.readouterr().err


def test_read_eval_dir(tmp_path):
    out = write_result(tmp_path / "e", "kitti", [tracklet("19-1", "Car", 1, 1)])
    src = read_eval_dir(out, "X")
    assert (src.label, src.dataset, src.split, src.iou_mode) == ("X", "kitti", "test", "exact")
    assert list(src.categories) == ["Car"] and src.categories["Car"]["frames"] == 2
    assert src.tracklets()[0]["tracklet_id"] == "19-1"
