"""The paper-layout KITTI table of ``mcstn reproduce``: this run beside the paper's numbers.

Columns: Car, Pedestrian, Van, Cyclist, Mean, each ``Success / Precision`` with the paper's
test frame counts in the header and this run's frame counts in their own row. This run's
cells are mean ± sample std over the sampling seeds; the Mean row pools every class's frames
per seed (as the paper's Mean does). Non-learned trackers, when evaluated, get a row each.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from mcstn.evaluation.results import EvaluationResult
from mcstn.evaluation.seeds import SeedStatistics
from mcstn.experiments import paper


def pooled_statistics(
    per_class: Mapping[str, Sequence[EvaluationResult]], seeds: Sequence[int]
) -> SeedStatistics:
    """Per seed, every class's result merged into one (the Mean row pools their frames)."""
    merged = [
        EvaluationResult.merged([res[k] for res in per_class.values()]) for k in range(len(seeds))
    ]
    return SeedStatistics.from_results(merged, seeds)


def table_rows(
    stats: SeedStatistics,
    label: str,
    baselines: Mapping[str, EvaluationResult] | None = None,
    digits: int = 1,
) -> tuple[list[str], list[list[str]]]:
    """(columns, rows of cells): the paper's row, this run's (mean ± std), the baselines',
    and the frame counts of this run."""
    columns = [c for c in paper.KITTI if c in stats.rows]  # paper order, Mean last

    def pair(s: float, p: float) -> str:
        return f"{s:.{digits}f} / {p:.{digits}f}"

    rows = [[paper.METHOD] + [pair(*paper.KITTI[c]) for c in columns]]
    rows.append([label] + [stats.cell(c, digits) for c in columns])
    for name, result in (baselines or {}).items():
        rows.append([name] + [pair(result.success(c), result.precision(c)) for c in columns])
    rows.append(["Frames (this run)"] + [str(stats.rows[c]["frames"]) for c in columns])
    return columns, rows


def header(columns: Sequence[str]) -> list[str]:
    return ["Method"] + [f"{c} ({paper.KITTI_FRAMES[c]})" for c in columns]


def markdown_table(columns: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    head = header(columns)
    rule = "|" + "|".join(["---"] + [":-:"] * len(columns)) + "|"
    lines = ["| " + " | ".join(head) + " |", rule]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def latex_table(columns: Sequence[str], rows: Sequence[Sequence[str]], caption: str) -> str:
    def tex(cell: str) -> str:
        return cell.replace("±", r"$\pm$").replace("_", r"\_")

    lines = [
        r"\begin{table}[t]",
        r"\centering",
        f"\\caption{{{tex(caption)}}}",
        r"\begin{tabular}{l" + "c" * len(columns) + "}",
        r"\toprule",
        " & ".join(tex(h) for h in header(columns)) + r" \\",
        r"\midrule",
    ]
    lines += [" & ".join(tex(c) for c in r) + r" \\" for r in rows]
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines)


def write_tables(
    out_dir: str | Path,
    stats: SeedStatistics,
    label: str,
    notes: Sequence[str] = (),
    baselines: Mapping[str, EvaluationResult] | None = None,
) -> dict[str, Path]:
    """``table.md``, ``table.tex`` and ``results.json`` in ``out_dir``; returns their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    columns, rows = table_rows(stats, label, baselines)
    caption = f"KITTI test split (scenes 19-20), Success / Precision; {stats.describe_seeds()}"
    md = [f"**{caption}**", "", markdown_table(columns, rows), "", f"IoU: {stats.iou_mode}"]
    md += list(notes)
    paths = {"md": out_dir / "table.md", "tex": out_dir / "table.tex"}
    paths["md"].write_text("\n".join(md) + "\n")
    paths["tex"].write_text(latex_table(columns, rows, caption) + "\n")
    data: dict[str, Any] = {
        "label": label,
        "seeds": stats.to_dict(),
        "paper": {c: list(v) for c, v in paper.KITTI.items()},
        "paper_frames": paper.KITTI_FRAMES,
        "baselines": {n: r.summary() for n, r in (baselines or {}).items()},
        "notes": list(notes),
    }
    paths["json"] = out_dir / "results.json"
    paths["json"].write_text(json.dumps(data, indent=2))
    return paths


__all__ = ["latex_table", "markdown_table", "pooled_statistics", "table_rows", "write_tables"]
