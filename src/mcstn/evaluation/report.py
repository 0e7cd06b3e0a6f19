"""Writing one evaluation's files: summary.json, table.txt, tracklets.csv, frames.csv."""

from __future__ import annotations

import json
from pathlib import Path

from mcstn.config import ExperimentConfig, save_config
from mcstn.evaluation.results import EvaluationResult


def write_evaluation(result: EvaluationResult, out_dir: Path, cfg: ExperimentConfig) -> Path:
    """Write the standard output files of an evaluation into ``out_dir``; returns it."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = {"summary": result.summary(), "meta": result.meta, "notes": result.notes}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    tables = [result.table(mode="exact"), "", result.table(mode="legacy")]
    (out_dir / "table.txt").write_text("\n".join(tables) + "\n")
    result.write_tracklets_csv(out_dir / "tracklets.csv")
    result.write_frames_csv(out_dir / "frames.csv")
    result.to_json(out_dir / "result.json")  # everything, for mcstn viz / report
    save_config(cfg, out_dir / "config.yaml")
    return out_dir
