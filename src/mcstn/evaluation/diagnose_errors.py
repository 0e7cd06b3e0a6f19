"""Errors of the zero-motion diagnostic (:mod:`mcstn.evaluation.diagnose`) and their
summaries, table and per-case CSV.

Errors are measured in the true box's canonical frame (metres): along its length (x) and width
(y) axes, ``*_error`` = mean absolute value, ``*_bias`` = mean signed value (prediction minus
truth); ``range_bias`` is the signed error along the sensor-to-object direction in the ground
plane (negative: towards the sensor); ``centre_error`` is the BEV centre distance.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from mcstn.geometry import boxes_to_box_frame, iou3d

SETTINGS = ("zero_offset", "displaced", "next_scan")
SETTING_NAMES = {"zero_offset": "true box", "displaced": "displaced", "next_scan": "next scan"}
SUMMARY_KEYS = (
    "objects",
    "iou3d",
    "centre_error_m",
    "length_error_m",
    "length_bias_m",
    "width_error_m",
    "width_bias_m",
    "range_bias_m",
    "z_bias_m",
    "yaw_error_deg",
)


def step_errors(pred: np.ndarray, true: np.ndarray, iou_mode: str = "exact") -> dict:
    """Per-case errors (each (B,)) of predicted boxes against the true boxes (see module)."""
    local = boxes_to_box_frame(pred, true)
    radial = true[:, :2] / np.maximum(np.linalg.norm(true[:, :2], axis=1, keepdims=True), 1e-9)
    yaw = np.abs(local[:, 6])
    iou = np.where(np.isfinite(pred).all(axis=1), iou3d(pred, true, iou_mode), np.nan)
    return {
        "iou3d": iou,  # NaN: a case the method did not measure
        "centre_error_m": np.hypot(local[:, 0], local[:, 1]),
        "length_m": local[:, 0],
        "width_m": local[:, 1],
        "range_m": np.sum((pred[:, :2] - true[:, :2]) * radial, axis=1),
        "z_m": local[:, 2],
        "yaw_error_deg": np.degrees(np.minimum(yaw, np.pi - yaw)),  # a half turn is no error
    }


def summarize_errors(errors: Mapping[str, np.ndarray]) -> dict:
    """Means over the cases of :func:`step_errors` (keys: :data:`SUMMARY_KEYS`); cases with
    a NaN IoU (not measured by the method) are left out."""
    measured = np.isfinite(errors["iou3d"])
    errors = {k: np.asarray(v)[measured] for k, v in errors.items()}
    n = len(errors["iou3d"])
    if n == 0:
        return {"objects": 0, **{k: None for k in SUMMARY_KEYS[1:]}}

    def mean(values) -> float:
        return float(np.mean(values))

    return {
        "objects": n,
        "iou3d": mean(errors["iou3d"]),
        "centre_error_m": mean(errors["centre_error_m"]),
        "length_error_m": mean(np.abs(errors["length_m"])),
        "length_bias_m": mean(errors["length_m"]),
        "width_error_m": mean(np.abs(errors["width_m"])),
        "width_bias_m": mean(errors["width_m"]),
        "range_bias_m": mean(errors["range_m"]),
        "z_bias_m": mean(errors["z_m"]),
        "yaw_error_deg": mean(errors["yaw_error_deg"]),
    }


def case_rows(method: str, cases: Sequence, errors: Mapping) -> list[dict]:
    rows = []
    for i, case in enumerate(cases):
        if not np.isfinite(errors["iou3d"][i]):
            continue  # a case the method does not measure
        rows.append(
            {
                "method": method,
                "category": case.obj.tracklet.category,
                "tracklet": case.obj.tracklet.id,
                "scene": case.obj.key[0],
                "frame": case.obj.key[1],
                "start": case.setting,
                "offset_index": case.offset_index,
                "points_in_box": case.obj.points,
                "range_m": float(np.hypot(*case.truth[:2])),
                **{k: float(v[i]) for k, v in errors.items()},
            }
        )
    return rows


def format_diagnostic_table(summary: Mapping[str, Mapping], title: str | None = None) -> str:
    """One row per class, start and method: objects, mean 3D IoU, BEV centre error and the
    errors along the box's length / width (mean |error| / signed bias), metres."""
    from mcstn.evaluation.results import order_categories
    from mcstn.evaluation.tables.render import aligned_lines as _render

    head = [
        [
            "Class",
            "Start",
            "Method",
            "Objects",
            "IoU 3D",
            "Centre err (m)",
            "Length err / bias (m)",
            "Width err / bias (m)",
            "Range bias (m)",
        ]
    ]
    body = []
    for cat in order_categories(summary):
        for setting in SETTINGS:
            for name, s in summary[cat].get(setting, {}).items():
                if not s["objects"]:
                    continue
                body.append(
                    [
                        cat,
                        SETTING_NAMES[setting],
                        name,
                        str(s["objects"]),
                        f"{s['iou3d']:.3f}",
                        f"{s['centre_error_m']:.3f}",
                        f"{s['length_error_m']:.3f} / {s['length_bias_m']:+.3f}",
                        f"{s['width_error_m']:.3f} / {s['width_bias_m']:+.3f}",
                        f"{s['range_bias_m']:+.3f}",
                    ]
                )
    lines = [title] if title else []
    if not body:
        return "\n".join([*lines, "no labelled object with enough points in the chosen frames"])
    lines.extend(_render(head, body, align_left=3))
    return "\n".join(lines)


def write_case_rows(rows: Sequence[Mapping], path) -> None:
    """One CSV line per case and method (the rows of :func:`diagnose_dataset`)."""
    import csv

    fields = list(rows[0]) if rows else ["method", "category", "tracklet"]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
