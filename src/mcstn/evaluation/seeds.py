"""Test-time seeds: the same evaluation with several point-sampling seeds, as mean ± std.

Point sampling (1024 search / 512 template points drawn with replacement, design §1) makes one
evaluation a single random draw. ``tracker.seed`` drives it; evaluating with seeds
``s0, s0 + 1, …`` and reporting each category's (and the Mean row's) Success and Precision as
mean ± sample standard deviation (ddof = 1; 0 for one seed) says how much of a difference
between two runs is that draw.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mcstn.config import ExperimentConfig
from mcstn.evaluation.results import MEAN, EvaluationResult, order_categories
from mcstn.evaluation.tables.render import Table


def seed_list(base: int, count: int) -> list[int]:
    """The ``count`` seeds ``base, base + 1, …`` (count >= 1)."""
    if count < 1:
        raise ValueError(f"the number of seeds must be >= 1, got {count}")
    return [int(base) + k for k in range(count)]


def seeded_config(cfg: ExperimentConfig, seed: int) -> ExperimentConfig:
    """A copy of ``cfg`` whose tracker samples points with ``seed``."""
    out = copy.deepcopy(cfg)
    out.tracker.seed = int(seed)
    return out


def mean_std(values: Sequence[float]) -> tuple[float, float]:
    """(mean, sample std with ddof 1; 0 for a single value)."""
    arr = np.asarray(values, dtype=np.float64)
    return float(arr.mean()), float(arr.std(ddof=1)) if len(arr) > 1 else 0.0


@dataclass
class SeedStatistics:
    """Per-category Success / Precision (0–100) of one evaluation repeated over ``seeds``.

    ``rows[cat]`` = {"frames", "tracklets", "success": [per seed], "precision": [per seed]};
    the last row is ``"Mean"`` (all categories' frames pooled, per seed).
    """

    seeds: list[int]
    iou_mode: str
    rows: dict[str, dict[str, Any]] = field(default_factory=dict)

    @classmethod
    def from_results(
        cls, results: Sequence[EvaluationResult], seeds: Sequence[int]
    ) -> SeedStatistics:
        if len(results) != len(seeds) or not results:
            raise ValueError("one evaluation result per seed is needed")
        first = results[0]
        cats = order_categories(c for r in results for c in r.categories)
        rows: dict[str, dict[str, Any]] = {}
        for cat in [*cats, MEAN]:
            rows[cat] = {
                "frames": first.num_frames(cat),
                "tracklets": first.num_tracklets(cat),
                "success": [r.success(cat) for r in results],
                "precision": [r.precision(cat) for r in results],
            }
        return cls([int(s) for s in seeds], first.iou_mode, rows)

    def success(self, category: str = MEAN) -> tuple[float, float]:
        """(mean, std) Success of ``category``."""
        return mean_std(self.rows[category]["success"])

    def precision(self, category: str = MEAN) -> tuple[float, float]:
        return mean_std(self.rows[category]["precision"])

    def _value(self, mean: float, std: float, digits: int) -> str:
        """``"m ± s"``; the mean alone for one seed (no spread to show)."""
        if len(self.seeds) == 1:
            return f"{mean:.{digits}f}"
        return f"{mean:.{digits}f} ± {std:.{digits}f}"

    def cell(self, category: str, digits: int = 1) -> str:
        """``"S ± s / P ± p"`` (``"S / P"`` for one seed)."""
        (s, s_sd), (p, p_sd) = self.success(category), self.precision(category)
        return f"{self._value(s, s_sd, digits)} / {self._value(p, p_sd, digits)}"

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"seeds": self.seeds, "iou_mode": self.iou_mode, "categories": {}}
        for cat, row in self.rows.items():
            (s, s_sd), (p, p_sd) = self.success(cat), self.precision(cat)
            out["categories"][cat] = {
                **row,
                "success_mean": s,
                "success_std": s_sd,
                "precision_mean": p,
                "precision_std": p_sd,
            }
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SeedStatistics:
        keep = ("frames", "tracklets", "success", "precision")
        rows = {c: {k: v[k] for k in keep} for c, v in data["categories"].items()}
        return cls(list(data["seeds"]), data["iou_mode"], rows)

    def describe_seeds(self) -> str:
        n, s = len(self.seeds), self.seeds
        if n == 1:
            return f"1 sampling seed ({s[0]})"
        return f"{n} sampling seeds ({s[0]}–{s[-1]}); mean ± std (ddof 1)"

    def table(self, title: str | None = None, digits: int = 1) -> str:
        """Text table: ``Category | Frames | Success | Precision``, cells ``mean ± std``."""
        body = []
        for cat in self.rows:
            (s, s_sd), (p, p_sd) = self.success(cat), self.precision(cat)
            cells = [str(self.rows[cat]["frames"]), self._value(s, s_sd, digits)]
            body.append((cat, [*cells, self._value(p, p_sd, digits)]))
        groups = [("", ["Frames", "Success", "Precision"])]
        notes = [f"IoU: {self.iou_mode}; {self.describe_seeds()}"]
        return Table(title, "Category", groups, body, notes).text()


def write_seed_statistics(stats: SeedStatistics, out_dir: Path, title: str | None = None) -> Path:
    """``seeds.json`` + ``seeds.txt`` in ``out_dir``; returns the JSON path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "seeds.txt").write_text(stats.table(title) + "\n")
    path = out_dir / "seeds.json"
    path.write_text(json.dumps(stats.to_dict(), indent=2))
    return path


__all__ = [
    "SeedStatistics",
    "mean_std",
    "seed_list",
    "seeded_config",
    "write_seed_statistics",
]
