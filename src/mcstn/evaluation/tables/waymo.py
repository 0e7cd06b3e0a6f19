"""The Waymo LiDAR-SOT tables: per class, Success / Precision (0-100) of the Easy, Medium and
Hard tracklets and their frame-weighted Mean (all frames of the class pooled, which equals the
frame-weighted average of the three rows).

Both tables rest on one per-difficulty summary, ``{class: {Easy|Medium|Hard|Mean: {frames,
success, precision}}}``: :func:`difficulty_summary` builds it from an
:class:`~mcstn.evaluation.results.EvaluationResult` (per-frame data), :func:`folder_levels`
from an ``mcstn eval`` folder (its tracklet rows pooled). :func:`waymo_table` draws one result
(rows Easy ... Mean, per class Frames / Success / Precision); :func:`paper_waymo_table` draws
eval folders in the paper's layout (per class the four difficulties, rows Frames / Success /
Precision of the paper, each label and the difference).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mcstn.errors import MCSTNError
from mcstn.evaluation.metrics import precision, success
from mcstn.evaluation.results import MEAN, EvaluationResult
from mcstn.evaluation.tables import paper_numbers as paper
from mcstn.evaluation.tables.eval_dirs import (
    EvalSource,
    combine_classes,
    display_name,
    mapping_notes,
    pooled,
    source_labels,
    source_notes,
)
from mcstn.evaluation.tables.render import (
    MISSING,
    Table,
    TableStyle,
    fmt_count_diff,
    fmt_diff,
    fmt_value,
)

LEVELS = ("easy", "medium", "hard")
ROWS = paper.WAYMO_LEVELS  # Easy, Medium, Hard, Mean
CLASS_ORDER = ("vehicle", "pedestrian", "cyclist")  # the paper's column order
MEAN_NOTE = "Mean = all frames of the class pooled (frame-weighted)"


def level_of(difficulties: Mapping[str, str], tracklet_id: str) -> str | None:
    """The row (Easy / Medium / Hard) of a tracklet; None without a known difficulty."""
    level = str(difficulties.get(tracklet_id, "")).lower()
    return level.capitalize() if level in LEVELS else None


# --------------------------------------------------------------------------- one result
def difficulty_summary(
    result: EvaluationResult, difficulties: Mapping[str, str], mode: str | None = None
) -> dict[str, dict[str, dict[str, Any]]]:
    """``{category: {row: {"frames", "tracklets", "success", "precision"}}}`` for rows Easy,
    Medium, Hard, Mean. ``difficulties``: tracklet_id -> easy / medium / hard; tracklets
    without one count in Mean only."""
    mode = mode or result.iou_mode
    out: dict[str, dict[str, dict[str, Any]]] = {}
    cats = result.categories
    cats = [c for c in CLASS_ORDER if c in cats] + [c for c in cats if c not in CLASS_ORDER]
    for cat in cats:
        groups = {row: [] for row in ROWS}
        for t in result.select(cat):
            level = level_of(difficulties, t.tracklet_id)
            if level:
                groups[level].append(t)
            groups[MEAN].append(t)
        rows = {}
        for row, members in groups.items():
            ious = np.concatenate([t.ious(mode) for t in members]) if members else np.zeros(0)
            dists = np.concatenate([t.distances for t in members]) if members else np.zeros(0)
            rows[row] = {
                "frames": int(len(ious)),
                "tracklets": len(members),
                "success": success(ious),
                "precision": precision(dists),
            }
        out[cat] = rows
    return out


def waymo_table(
    result: EvaluationResult,
    difficulties: Mapping[str, str],
    mode: str | None = None,
    digits: int = 1,
    title: str | None = "Waymo LiDAR-SOT",
) -> str:
    """Text table: rows Easy / Medium / Hard / Mean, per class the columns Frames, Success,
    Precision. ``difficulties``: tracklet_id -> difficulty (e.g. ``WaymoSOT.difficulties()``)."""
    mode = mode or result.iou_mode
    summary = difficulty_summary(result, difficulties, mode)
    groups = [(cat, ["Frames", "Success", "Precision"]) for cat in summary]
    body = []
    for row in ROWS:
        cells = []
        for cat in summary:
            r = summary[cat][row]
            cells += [str(r["frames"]), f"{r['success']:.{digits}f}"]
            cells.append(f"{r['precision']:.{digits}f}")
        body.append((row, cells))
    notes = [f"IoU: {mode}; {MEAN_NOTE}"]
    missing = sum(1 for t in result.tracklets if level_of(difficulties, t.tracklet_id) is None)
    if missing:
        notes.append(f"{missing} tracklet(s) without a difficulty are counted in Mean only")
    notes.extend(result.notes)
    style = TableStyle(group_labels="first")
    return Table(title, "Difficulty", groups, body, notes, style=style).text()


# --------------------------------------------------------------------------- eval folders
def find_difficulties(source: EvalSource, waymo_root: str | Path | None = None) -> dict | None:
    """tracklet id -> difficulty for a Waymo folder: from its meta (``difficulties``), else
    from the LiDAR-SOT tree (``waymo_root`` or the folder's ``data.root``); None if neither."""
    if isinstance(source.meta.get("difficulties"), dict):
        return dict(source.meta["difficulties"])
    root = Path(waymo_root or source.root or "")
    if not str(root) or not (root / "benchmark").is_dir():
        return None
    from mcstn.data.waymo_sot import WaymoSOT

    try:
        return WaymoSOT(root, category=list(source.categories)).difficulties()
    except MCSTNError:
        return None


def folder_levels(
    source: EvalSource, difficulties: Mapping[str, str] | None
) -> dict[str, dict[str, dict[str, Any]]]:
    """``{class: {Easy|Medium|Hard|Mean: {frames, success, precision}}}`` of one folder (Mean
    from its summary, a difficulty only where the folder has tracklets of it)."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    tracks = source.tracklets() if difficulties else []
    for cat, row in source.categories.items():
        levels: dict[str, dict[str, Any]] = {MEAN: dict(row)}
        for level in ROWS[:-1] if difficulties else ():
            members = [
                t
                for t in tracks
                if t["category"] == cat and level_of(difficulties, t["tracklet_id"]) == level
            ]
            if members:
                levels[level] = {
                    "frames": sum(t["frames"] for t in members),
                    "success": pooled(members, "success"),
                    "precision": pooled(members, "precision"),
                }
        out[cat] = levels
    return out


def _label_levels(
    sources: Sequence[EvalSource], waymo_root: str | Path | None, notes: list[str]
) -> dict[str, dict[str, dict[str, dict[str, Any]]]]:
    """Per row label, the classes of its folders and their per-difficulty rows (a folder
    without difficulty lists adds a note and its Mean only)."""
    ours: dict[str, dict[str, dict[str, dict[str, Any]]]] = {}
    for label in source_labels(sources):
        merged: dict[str, dict[str, dict[str, Any]]] = {}
        mine = [s for s in sources if s.label == label]
        combine_classes(mine)  # a class from one folder only
        for s in mine:
            diffs = find_difficulties(s, waymo_root)
            if diffs is None:
                notes.append(
                    f"{s.path}: no difficulty lists found (meta or LiDAR-SOT tree; "
                    "--waymo-root): Mean only"
                )
            merged.update(folder_levels(s, diffs))
        ours[label] = merged
    return ours


def _paper_cells(
    kind: str, levels: Mapping[str, Mapping[str, Any]] | None, cats: Iterable[str], digits: int
) -> list[str]:
    """One row of the paper table: ``kind`` frames / success / precision (``*_diff``: ours -
    paper); ``levels`` the label's classes (None: the paper's row)."""
    out = []
    for c in cats:
        for lv in ROWS:
            p = paper.WAYMO.get(c, {}).get(lv)
            f = paper.WAYMO_FRAMES.get(c, {}).get(lv)
            r = levels.get(c, {}).get(lv) if levels is not None else None
            if kind == "frames":
                n = f if levels is None else (None if r is None else int(r["frames"]))
                out.append(MISSING if n is None else str(n))
            elif kind == "frames_diff":
                out.append(fmt_count_diff(None if r is None else int(r["frames"]), f))
            else:
                k = 0 if kind.startswith("success") else 1
                value = None if r is None else float(r["success" if k == 0 else "precision"])
                ref = p[k] if p else None
                if kind.endswith("_diff"):
                    out.append(fmt_diff(value, ref, digits))
                else:
                    out.append(fmt_value(ref if levels is None else value, digits=digits))
    return out


def paper_waymo_table(
    sources: Sequence[EvalSource],
    digits: int = 1,
    waymo_root: str | Path | None = None,
) -> Table:
    """Waymo table (paper layout): per class Easy / Medium / Hard / Mean columns; rows Frames,
    Success and Precision of the paper, each label and the difference."""
    cats = list(paper.WAYMO)
    present = [c for s in sources for c in s.categories]
    cats += [c for c in dict.fromkeys(present) if c not in cats]
    groups = [(display_name(c), list(ROWS)) for c in cats]
    notes = source_notes(sources)
    ours = _label_levels(sources, waymo_root, notes)
    body: list[tuple[str, list[str]]] = []
    rules: set[int] = set()
    for kind, name in (("frames", "Frames"), ("success", "Success"), ("precision", "Precision")):
        body.append((f"{name}: {paper.METHOD}", _paper_cells(kind, None, cats, digits)))
        for label, levels in ours.items():
            levels = levels if label else {}  # an empty label shows no numbers
            body.append((f"{name}: {label}", _paper_cells(kind, levels, cats, digits)))
            diff = _paper_cells(f"{kind}_diff", levels, cats, digits)
            body.append((f"{name}: {label} − paper", diff))
        rules.add(len(body) - 1)
    notes.append(MEAN_NOTE)
    notes.extend(mapping_notes(sources))
    return Table(
        f"Waymo LiDAR-SOT — Success / Precision (paper: {paper.METHOD})",
        "Row",
        groups,
        body,
        notes,
        rules,
        label="table:waymo",
    )


__all__ = [
    "CLASS_ORDER",
    "LEVELS",
    "ROWS",
    "difficulty_summary",
    "find_difficulties",
    "folder_levels",
    "level_of",
    "paper_waymo_table",
    "waymo_table",
]
