"""The KITTI table of ``mcstn reproduce`` (Markdown, LaTeX, JSON) from fixed seed statistics."""

from __future__ import annotations

import json

from mcstn.evaluation.seeds import SeedStatistics
from mcstn.evaluation.tables.reproduce import write_tables

ROWS = {
    "Car": {"frames": 5, "tracklets": 1, "success": [60.0, 62.5], "precision": [70.0, 71.0]},
    "Cyclist": {"frames": 3, "tracklets": 1, "success": [40.0, 40.0], "precision": [50.25, 50.0]},
    "Mean": {"frames": 8, "tracklets": 2, "success": [52.5, 54.1], "precision": [62.6, 63.1]},
}
CAPTION = (
    "KITTI test split (scenes 19-20), Success / Precision; 2 sampling seeds (0–1); "
    "mean ± std (ddof 1)"
)
ROW = "61.2 ± 1.8 / 70.5 ± 0.7 | 40.0 ± 0.0 / 50.1 ± 0.2 | 53.3 ± 1.1 / 62.9 ± 0.4"


def test_markdown_latex_and_json(tmp_path):
    stats = SeedStatistics([0, 1], "legacy", ROWS)
    paths = write_tables(tmp_path, stats, "MCSTN (this run, clean)", ["data: /k_t", "n"])
    assert paths["md"].read_text() == "\n".join(
        [
            f"**{CAPTION}**",
            "",
            "| Method | Car (6424) | Cyclist (308) | Mean (14068) |",
            "|---|:-:|:-:|:-:|",
            "| MCSTN (paper) | 73.6 / 84.7 | 41.4 / 54.6 | 64.6 / 82.7 |",
            f"| MCSTN (this run, clean) | {ROW} |",
            "| Frames (this run) | 5 | 3 | 8 |",
            "",
            "IoU: legacy",
            "data: /k_t",
            "n",
            "",
        ]
    )
    tex_row = ROW.replace("±", "$\\pm$").replace(" | ", " & ")
    assert paths["tex"].read_text() == "\n".join(
        [
            "\\begin{table}[t]",
            "\\centering",
            "\\caption{" + CAPTION.replace("±", "$\\pm$") + "}",
            "\\begin{tabular}{lccc}",
            "\\toprule",
            "Method & Car (6424) & Cyclist (308) & Mean (14068) \\\\",
            "\\midrule",
            "MCSTN (paper) & 73.6 / 84.7 & 41.4 / 54.6 & 64.6 / 82.7 \\\\",
            f"MCSTN (this run, clean) & {tex_row} \\\\",
            "Frames (this run) & 5 & 3 & 8 \\\\",
            "\\bottomrule",
            "\\end{tabular}",
            "\\end{table}",
            "",
        ]
    )
    data = json.loads(paths["json"].read_text())
    assert data["paper_frames"]["Cyclist"] == 308 and data["notes"] == ["data: /k_t", "n"]
    assert data["seeds"]["categories"]["Car"]["success"] == [60.0, 62.5]
