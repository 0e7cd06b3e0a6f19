"""The paper's KITTI, nuScenes and Waymo tables (Tables I-III) from ``mcstn eval`` folders:
per class Frames / Success / Precision (0-100) and the Mean, next to the paper's numbers and
the difference (ours - paper). Folders of one row label are combined class by class; a Mean
pools the label's classes frame-weighted (:func:`~mcstn.evaluation.tables.eval_dirs.pooled`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from mcstn.evaluation.results import MEAN
from mcstn.evaluation.tables import paper_numbers as paper
from mcstn.evaluation.tables.eval_dirs import (
    EvalSource,
    ReportError,
    combine_classes,
    display_name,
    mapping_notes,
    pooled,
    source_labels,
    source_notes,
)
from mcstn.evaluation.tables.render import MISSING, Table, fmt_count_diff, fmt_diff, fmt_value
from mcstn.evaluation.tables.waymo import paper_waymo_table

DATASETS = ("kitti", "nuscenes", "waymo")  # the paper's table order
DATASET_NAMES = {"kitti": "KITTI", "nuscenes": "nuScenes"}


def _paper_cells(cats: Sequence[str], numbers: Mapping, frames: Mapping, digits: int) -> list:
    out = []
    for c in [*cats, MEAN]:
        p, f = numbers.get(c), frames.get(c)
        out += [
            MISSING if f is None else str(f),
            fmt_value(p[0] if p else None, digits=digits),
            fmt_value(p[1] if p else None, digits=digits),
        ]
    return out


def _with_mean(rows: Mapping[str, Any], cats: Sequence[str]) -> dict[str, Any]:
    """The label's rows of ``cats`` and their pooled Mean (None where a class is missing)."""
    ours = {c: rows.get(c) for c in cats}
    have = [r for r in ours.values() if r]
    ours[MEAN] = (
        {
            "frames": sum(int(r["frames"]) for r in have),
            "success": pooled(have, "success"),
            "precision": pooled(have, "precision"),
        }
        if have
        else None
    )
    return ours


def _label_cells(
    ours: Mapping[str, Any], cats: Sequence[str], numbers: Mapping, frames: Mapping, digits: int
) -> tuple[list[str], list[str]]:
    """(this label's cells, its differences to the paper)."""
    line, diff = [], []
    for c in [*cats, MEAN]:
        r, p, f = ours.get(c), numbers.get(c), frames.get(c)
        n = int(r["frames"]) if r else None
        s_ = float(r["success"]) if r else None
        pr = float(r["precision"]) if r else None
        line += [MISSING if n is None else str(n), fmt_value(s_, digits=digits)]
        line.append(fmt_value(pr, digits=digits))
        diff += [
            fmt_count_diff(n, f),
            fmt_diff(s_, p[0] if p else None, digits),
            fmt_diff(pr, p[1] if p else None, digits),
        ]
    return line, diff


def class_table(dataset: str, sources: Sequence[EvalSource], digits: int = 1) -> Table:
    """KITTI or nuScenes table: per class Frames / Success / Precision and Mean; rows: the
    paper, each label and its difference to the paper."""
    numbers, frames = paper.dataset_numbers(dataset)
    cats = [c for c in numbers if c != MEAN]
    present = [c for s in sources for c in s.categories]
    cats += [c for c in dict.fromkeys(present) if c not in cats]
    groups = [(display_name(c), ["Frames", "Success", "Precision"]) for c in [*cats, MEAN]]
    body = [(paper.METHOD, _paper_cells(cats, numbers, frames, digits))]
    rules = {0}
    notes = source_notes(sources)
    paper_cats = [c for c in numbers if c != MEAN]
    for label in source_labels(sources):
        rows = combine_classes([s for s in sources if s.label == label])
        ours = _with_mean(rows, cats)
        line, diff = _label_cells(ours, cats, numbers, frames, digits)
        body.append((label, line))
        body.append((f"{label} − paper", diff))
        rules.add(len(body) - 1)
        if ours[MEAN] and any(not ours.get(c) for c in paper_cats):
            notes.append(
                f"{label}: Mean pools {', '.join(display_name(c) for c in rows)} only "
                f"(the paper's Mean pools {', '.join(display_name(c) for c in paper_cats)})"
            )
    if dataset != "kitti":
        notes.extend(mapping_notes(sources))
    name = DATASET_NAMES.get(dataset, dataset)
    return Table(
        f"{name} — Success / Precision (paper: {paper.METHOD})",
        "Method",
        groups,
        body,
        notes,
        rules,
        label=f"table:{dataset}",
    )


def dataset_tables(
    sources: Sequence[EvalSource], digits: int = 1, waymo_root: str | Path | None = None
) -> list[Table]:
    """One table per dataset present (KITTI, nuScenes, Waymo order)."""
    tables = []
    for dataset in DATASETS:
        mine = [s for s in sources if s.dataset == dataset]
        if not mine:
            continue
        if dataset == "waymo":
            tables.append(paper_waymo_table(mine, digits, waymo_root))
        else:
            tables.append(class_table(dataset, mine, digits))
    unknown = sorted({s.dataset for s in sources} - set(DATASETS))
    if unknown:
        raise ReportError(f"the paper has no table for dataset(s) {', '.join(unknown)}")
    return tables


__all__ = ["class_table", "dataset_tables"]
