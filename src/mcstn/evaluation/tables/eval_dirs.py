"""``mcstn eval`` output folders read back for the paper-layout tables: :class:`EvalSource`
(per-class rows of ``summary.json``, the run's dataset / split from ``config.yaml``, per-tracklet
rows of ``tracklets.csv``) and the labels and notes of a set of folders.

Pooling: a class's Success (Precision) over several tracklets, and the Mean over several
classes, is the frame-weighted average of the parts' values (the curves are averages of
per-frame indicators and the trapezoid rule is linear), so tables can be built from the small
``summary.json`` / ``tracklets.csv`` files without the per-frame data (:func:`pooled`).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from mcstn.errors import MCSTNError
from mcstn.evaluation.results import MEAN


class ReportError(MCSTNError, ValueError):
    """An input folder of ``mcstn report`` is missing or not an evaluation / study folder."""


@dataclass
class EvalSource:
    """One ``mcstn eval`` output folder: per-class rows ``{frames, tracklets, success,
    precision}`` (primary IoU mode), its dataset, split, notes and per-tracklet rows."""

    path: Path
    label: str
    dataset: str
    split: str
    iou_mode: str
    categories: dict[str, dict[str, Any]]
    notes: list[str] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)
    class_mapping: dict[str, str] = field(default_factory=dict)
    root: str = ""

    def tracklets(self) -> list[dict[str, Any]]:
        """Per-tracklet rows of ``tracklets.csv`` (frames, success in the primary mode,
        precision)."""
        path = self.path / "tracklets.csv"
        if not path.is_file():
            raise ReportError(f"{path} not found (needed for per-difficulty rows)")
        key = "success_legacy" if self.iou_mode == "legacy" else "success_exact"
        with path.open(newline="") as fh:
            return [
                {
                    "tracklet_id": r["tracklet_id"],
                    "category": r["category"],
                    "frames": int(r["frames"]),
                    "success": float(r[key]),
                    "precision": float(r["precision"]),
                }
                for r in csv.DictReader(fh)
            ]


def read_eval_dir(path: str | Path, label: str = "Ours") -> EvalSource:
    """Read an ``mcstn eval --out`` folder (``summary.json`` + ``config.yaml``)."""
    path = Path(path)
    summary_path = path / "summary.json"
    if not summary_path.is_file():
        raise ReportError(f"{path}: not an evaluation folder (no summary.json)")
    try:
        data = json.loads(summary_path.read_text())
        summary = data["summary"]
        rows = dict(summary["categories"])
    except (ValueError, KeyError, TypeError) as exc:
        raise ReportError(f"{summary_path}: unreadable ({exc})") from None
    meta = dict(data.get("meta") or {})
    cfg: dict[str, Any] = {}
    if (path / "config.yaml").is_file():
        cfg = yaml.safe_load((path / "config.yaml").read_text()) or {}
    data_cfg = cfg.get("data") or {}
    dataset = str(data_cfg.get("dataset") or meta.get("dataset") or "kitti")
    rows.pop(MEAN, None)
    return EvalSource(
        path=path,
        label=label,
        dataset=dataset,
        split=str(meta.get("split", data_cfg.get("test_split", "?"))),
        iou_mode=str(summary.get("iou_mode", "exact")),
        categories=rows,
        notes=list(data.get("notes") or []),
        meta=meta,
        class_mapping=dict(data_cfg.get("class_mapping") or {}),
        root=str(data_cfg.get("root") or meta.get("root") or ""),
    )


def pooled(rows: Iterable[Mapping[str, Any]], key: str) -> float | None:
    """Frame-weighted average of ``row[key]`` (the pooled value; see the module docstring)."""
    rows = [r for r in rows if r.get("frames")]
    total = sum(int(r["frames"]) for r in rows)
    if not total:
        return None
    return sum(float(r[key]) * int(r["frames"]) for r in rows) / total


def display_name(cat: str) -> str:
    """A class name as a table shows it (``vehicle`` -> ``Vehicle``)."""
    return cat[:1].upper() + cat[1:]


def combine_classes(sources: Sequence[EvalSource]) -> dict[str, dict[str, Any]]:
    """Class rows of several folders of one row label (a class may come from one only)."""
    rows: dict[str, dict[str, Any]] = {}
    owner: dict[str, Path] = {}
    for s in sources:
        for cat, row in s.categories.items():
            if cat in rows:
                raise ReportError(
                    f"class {cat} of {s.label!r} is in two folders ({owner[cat]}, {s.path}); "
                    "give each run its own label (LABEL=DIR)"
                )
            rows[cat], owner[cat] = row, s.path
    return rows


def source_labels(sources: Sequence[EvalSource]) -> list[str]:
    """The row labels of ``sources``, in first-seen order."""
    out: list[str] = []
    for s in sources:
        if s.label not in out:
            out.append(s.label)
    return out


def source_notes(sources: Sequence[EvalSource]) -> list[str]:
    """IoU mode(s) and split(s), then per label its folders and their classes."""
    notes: list[str] = []
    modes = sorted({s.iou_mode for s in sources})
    splits = sorted({s.split for s in sources})
    notes.append(f"IoU: {', '.join(modes)}; split: {', '.join(splits)}")
    for label in source_labels(sources):
        parts = [
            f"{s.path} ({', '.join(display_name(c) for c in s.categories)})"
            for s in sources
            if s.label == label
        ]
        notes.append(f"{label}: {'; '.join(parts)}")
    return notes


def mapping_notes(sources: Sequence[EvalSource]) -> list[str]:
    """The class mapping (dataset class -> KITTI-trained model) of every class shown."""
    notes: list[str] = []
    for s in sources:
        for n in s.notes:
            if n.startswith("class mapping") and n not in notes:
                notes.append(n)
        for cat in s.categories:
            if not any(n.startswith(f"class mapping: {cat} ->") for n in notes):
                model = s.class_mapping.get(cat)
                if model:
                    notes.append(f"class mapping: {cat} -> KITTI-trained {model} model")
    return notes


__all__ = [
    "EvalSource",
    "ReportError",
    "combine_classes",
    "display_name",
    "mapping_notes",
    "pooled",
    "read_eval_dir",
    "source_labels",
    "source_notes",
]
