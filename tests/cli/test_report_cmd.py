"""``mcstn report``: an ablation study folder's tables, and folders it rejects."""

from __future__ import annotations

import json

from mcstn.cli.main import main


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
