"""The paper-layout KITTI table of ``mcstn reproduce``: this run beside the paper's numbers.

Columns: Car, Pedestrian, Van, Cyclist, Mean, each ``Success / Precision`` with the paper's
test frame counts in the header and this run's frame counts in their own row. This run's
cells are mean ± sample std over the sampling seeds; the Mean row pools every class's frames
per seed (as the paper's Mean does). Non-learned trackers, when evaluated, get a row each.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from mcstn.evaluation.results import EvaluationResult
from mcstn.evaluation.seeds import SeedStatistics
from mcstn.evaluation.tables import paper_numbers as paper
from mcstn.evaluation.tables.render import Table, TableStyle, fmt_pair

# the table of mcstn reproduce: centred columns, plain notes, a top float, no group bars
REPRODUCE_STYLE = TableStyle(
    markdown_align=("---", ":-:"),
    markdown_escape=False,
    note_prefix="",
    latex_placement="t",
    latex_group_bars=False,
    latex_symbols={"±": "$\\pm$", "_": "\\_"},
)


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
    rows = [[paper.METHOD] + [fmt_pair(*paper.KITTI[c], digits) for c in columns]]
    rows.append([label] + [stats.cell(c, digits) for c in columns])
    for name, result in (baselines or {}).items():
        rows.append(
            [name] + [fmt_pair(result.success(c), result.precision(c), digits) for c in columns]
        )
    rows.append(["Frames (this run)"] + [str(stats.rows[c]["frames"]) for c in columns])
    return columns, rows


def header(columns: Sequence[str]) -> list[str]:
    """``Method`` and each column with the paper's frame count, e.g. ``Car (6424)``."""
    return ["Method"] + [f"{c} ({paper.KITTI_FRAMES[c]})" for c in columns]


def reproduce_table(
    columns: Sequence[str],
    rows: Sequence[Sequence[str]],
    caption: str,
    notes: Sequence[str] = (),
) -> Table:
    """The rows of :func:`table_rows` as a :class:`Table` in :data:`REPRODUCE_STYLE`."""
    body = [(r[0], list(r[1:])) for r in rows]
    head = header(columns)
    return Table(caption, head[0], [("", head[1:])], body, list(notes), style=REPRODUCE_STYLE)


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
    table = reproduce_table(columns, rows, caption, [f"IoU: {stats.iou_mode}", *notes])
    paths = {"md": out_dir / "table.md", "tex": out_dir / "table.tex"}
    paths["md"].write_text(table.markdown() + "\n")
    paths["tex"].write_text(replace(table, notes=[]).latex() + "\n")  # the notes: Markdown only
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


__all__ = [
    "REPRODUCE_STYLE",
    "header",
    "pooled_statistics",
    "reproduce_table",
    "table_rows",
    "write_tables",
]
