"""Writing one evaluation's files: summary.json, table.txt, tracklets.csv, frames.csv,
result.json, config.yaml; with baselines also their files under ``baselines/<name>/`` and a
comparison table of all methods."""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from pathlib import Path

from mcstn.config import ExperimentConfig, save_config
from mcstn.evaluation.results import EvaluationResult
from mcstn.evaluation.tables.comparison import format_comparison_table


def method_slug(name: str) -> str:
    """A folder name for a method: ``"Registration (ICP)"`` -> ``"registration_icp"``."""
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_") or "method"


def write_evaluation(
    result: EvaluationResult,
    out_dir: Path,
    cfg: ExperimentConfig,
    baselines: Mapping[str, EvaluationResult] | None = None,
    method_name: str = "MCSTN",
    title: str | None = None,
) -> Path:
    """Write the standard output files of an evaluation into ``out_dir``; returns it.

    ``baselines`` (name -> result on the same tracklets): each gets summary.json, table.txt,
    tracklets.csv, frames.csv and result.json in ``baselines/<slug>/``; the top-level
    summary.json gains ``"methods"`` (every method's summary) and ``"comparison"`` (the
    table, headed ``title``), and table.txt starts with the comparison."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = {"summary": result.summary(), "meta": result.meta, "notes": result.notes}
    tables = [result.table(mode="exact"), "", result.table(mode="legacy")]
    if baselines:
        methods = {method_name: result, **baselines}
        comparison = format_comparison_table(methods, title=title)
        summary["methods"] = {name: r.summary() for name, r in methods.items()}
        summary["comparison"] = comparison
        tables = [comparison, "", *tables]
        for name, baseline in baselines.items():
            _write_method_files(baseline, out_dir / "baselines" / method_slug(name))
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    (out_dir / "table.txt").write_text("\n".join(tables) + "\n")
    result.write_tracklets_csv(out_dir / "tracklets.csv")
    result.write_frames_csv(out_dir / "frames.csv")
    result.to_json(out_dir / "result.json")  # everything, for mcstn viz / report
    save_config(cfg, out_dir / "config.yaml")
    return out_dir


def _write_method_files(result: EvaluationResult, out_dir: Path) -> None:
    """summary.json, table.txt, tracklets.csv, frames.csv and result.json of one method."""
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = {"summary": result.summary(), "meta": result.meta, "notes": result.notes}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    (out_dir / "table.txt").write_text(result.table(mode="exact") + "\n")
    result.write_tracklets_csv(out_dir / "tracklets.csv")
    result.write_frames_csv(out_dir / "frames.csv")
    result.to_json(out_dir / "result.json")
