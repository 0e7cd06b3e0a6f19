"""The Waymo LiDAR-SOT table (as in the paper): per class, Success / Precision of the Easy,
Medium and Hard tracklets and their frame-weighted Mean (all frames of the class pooled, which
equals the frame-weighted average of the three rows). Success / Precision are 0-100."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from mcstn.evaluation.metrics import precision, success
from mcstn.evaluation.results import EvaluationResult, _render

LEVELS = ("easy", "medium", "hard")
ROWS = ("Easy", "Medium", "Hard", "Mean")
CLASS_ORDER = ("vehicle", "pedestrian", "cyclist")  # the paper's column order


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
        tracks = result.select(cat)
        groups = {row: [] for row in ROWS}
        for t in tracks:
            level = str(difficulties.get(t.tracklet_id, "")).lower()
            if level in LEVELS:
                groups[level.capitalize()].append(t)
            groups["Mean"].append(t)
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
    cats = list(summary)
    head1, head2 = ["Difficulty"], [""]
    for cat in cats:
        head1 += [cat, "", ""]
        head2 += ["Frames", "Success", "Precision"]
    body = []
    for row in ROWS:
        line = [row]
        for cat in cats:
            r = summary[cat][row]
            line += [str(r["frames"]), f"{r['success']:.{digits}f}", f"{r['precision']:.{digits}f}"]
        body.append(line)
    lines = [title] if title else []
    lines.extend(_render([head1, head2], body, align_left=1))
    lines.append(f"IoU: {mode}; Mean = all frames of the class pooled (frame-weighted)")
    missing = sum(
        1
        for t in result.tracklets
        if str(difficulties.get(t.tracklet_id, "")).lower() not in LEVELS
    )
    if missing:
        lines.append(f"{missing} tracklet(s) without a difficulty are counted in Mean only")
    lines.extend(result.notes)
    return "\n".join(lines)


__all__ = ["LEVELS", "ROWS", "difficulty_summary", "waymo_table"]
