"""A study's results: mean / sample std over seeds per variant (``results.json``) and the
files rendered from them (tables, plot)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mcstn.config import ExperimentConfig
from mcstn.evaluation.tables import paper_numbers as paper
from mcstn.experiments.ablation.jobs import SPLITS
from mcstn.experiments.ablation.studies import Study


def _stat(values: Sequence[float]) -> dict[str, Any]:
    n = len(values)
    if not n:
        return {"mean": None, "std": None, "n": 0, "values": []}
    mean = sum(values) / n
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1)) if n > 1 else 0.0
    return {"mean": mean, "std": std, "n": n, "values": list(values)}


def aggregate(
    study: Study,
    records: Sequence[dict[str, Any]],
    base: ExperimentConfig,
    seeds: int,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The content of ``results.json``: per variant its runs and mean / sample std over seeds
    of Success and Precision on each split, with the paper's (test) numbers."""
    variants = []
    for v in study.variants:
        runs = sorted((r for r in records if r["variant"] == v.name), key=lambda r: r["seed_index"])
        entry: dict[str, Any] = {
            "name": v.name,
            "label": v.label,
            "row": v.row,
            "column": v.column,
            "overrides": list(v.overrides),
            "paper": list(study.paper[v.name]) if v.name in study.paper else None,
            "runs": runs,
        }
        for split in SPLITS:
            done = [r[split] for r in runs if r.get(split)]
            entry[split] = {
                "success": _stat([d["success"] for d in done]),
                "precision": _stat([d["precision"] for d in done]),
                "frames": done[0]["frames"] if done else None,
            }
        variants.append(entry)
    return {
        "study": study.name,
        "title": study.title,
        "description": study.description,
        "row_header": study.row_header,
        "paper_table": paper.ABLATION_TABLES.get(study.name, ""),
        "dataset": base.data.dataset,
        "category": base.data.category,
        "splits": {s: getattr(base.data, f"{s}_split") for s in SPLITS},
        "iou_mode": base.eval.iou_mode,
        "seeds": seeds,
        "variants": variants,
        **(extra or {}),
    }


def write_outputs(results: dict[str, Any], study_dir: str | Path, plot: bool = True) -> dict:
    """results.json, table.txt / table.md / table.tex (and plot.png) in ``study_dir``."""
    from mcstn.evaluation.tables.ablation import ablation_tables, plot_ablation
    from mcstn.evaluation.tables.render import render

    study_dir = Path(study_dir)
    study_dir.mkdir(parents=True, exist_ok=True)
    tmp = study_dir / "results.json.tmp"
    tmp.write_text(json.dumps(results, indent=2, default=str))
    tmp.replace(study_dir / "results.json")
    tables = ablation_tables(results)
    paths = {"results": study_dir / "results.json"}
    for fmt, name in (("text", "table.txt"), ("markdown", "table.md"), ("latex", "table.tex")):
        (study_dir / name).write_text(render(tables, fmt))
        paths[fmt] = study_dir / name
    if plot:
        paths["plot"] = plot_ablation(results, study_dir / "plot.png")
    return paths
