"""An ablation study's tables in the paper's layout (Tables IV-VIII) and its bar plot, from the
study's ``results.json`` (written by :mod:`mcstn.experiments.ablation`): ours on the test
split, ours on the validation split, the paper's numbers and the difference (ours test -
paper). Success / Precision 0-100; cells are mean ± sample std over seeds.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mcstn.evaluation.tables.render import Table, fmt_diff, fmt_value


def _agg(entry: Mapping[str, Any] | None, split: str, metric: str) -> tuple[float | None, Any]:
    if not entry:
        return None, None
    agg = (entry.get(split) or {}).get(metric) or {}
    if agg.get("mean") is None:
        return None, None
    n = int(agg.get("n", 1))
    return float(agg["mean"]), (float(agg["std"]) if n > 1 else None)


def ablation_layout(results: Mapping[str, Any]) -> tuple[list[str], list[str | None], dict]:
    """(row keys, column groups, {(row, column): variant entry}) of a study's results."""
    rows: list[str] = []
    cols: list[str | None] = []
    cells: dict[tuple[str, str | None], Mapping[str, Any]] = {}
    for v in results["variants"]:
        row, col = str(v["row"]), v.get("column")
        if row not in rows:
            rows.append(row)
        if col not in cols:
            cols.append(col)
        cells[(row, col)] = v
    return rows, cols, cells


def ablation_tables(results: Mapping[str, Any], digits: int = 1) -> list[Table]:
    """The study's result in the paper's layout: ours (test), ours (val), paper, ours - paper.
    Cells are mean ± std over seeds (sample std) when a variant has several seeds."""
    rows, cols, cells = ablation_layout(results)
    seeds = results.get("seeds", 1)
    groups = [(c or "", ["Success", "Precision"]) for c in cols]
    title = results.get("title", results["study"])
    where = f"{results.get('dataset', 'kitti')} {results.get('category', '')}".strip()
    iou = results.get("iou_mode", "exact")

    def build(kind: str) -> Table:
        body = []
        for r in rows:
            line = []
            for c in cols:
                v = cells.get((r, c))
                p = (v or {}).get("paper")
                for k, metric in enumerate(("success", "precision")):
                    if kind == "paper":
                        line.append(fmt_value(p[k] if p else None, digits=digits))
                        continue
                    split = "val" if kind == "val" else "test"
                    mean, std = _agg(v, split, metric)
                    if kind == "diff":
                        line.append(fmt_diff(mean, p[k] if p else None, digits))
                    else:
                        line.append(fmt_value(mean, std, digits))
            body.append((r, line))
        heading = {
            "test": f"{title} — ours, test split ({where})",
            "val": f"{title} — ours, validation split ({where})",
            "paper": f"{title} — paper, {results.get('paper_table', '')}".rstrip(", "),
            "diff": f"{title} — ours (test) − paper",
        }[kind]
        notes = []
        if kind in ("test", "val"):
            notes.append(
                f"IoU: {iou}; {seeds} seed(s) per variant"
                + ("; mean ± sample std over seeds" if seeds > 1 else "")
            )
            missing = [
                v["name"] for v in results["variants"] if _agg(v, kind, "success")[0] is None
            ]
            if missing:
                notes.append(f"not finished: {', '.join(missing)}")
        if kind == "paper":
            notes.append("the paper's ablations are on KITTI Car, test split")
        return Table(heading, results.get("row_header", "Variant"), groups, body, notes)

    return [build("test"), build("val"), build("paper"), build("diff")]


def plot_ablation(results: Mapping[str, Any], path: str | Path) -> Path:
    """Bar plot of test Success / Precision per variant (error bars: std over seeds), the
    paper's numbers as markers. Uses the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    import numpy as np

    variants = list(results["variants"])
    labels = [v["label"].replace(" / ", "\n") for v in variants]
    x = np.arange(len(variants))
    fig, ax = plt.subplots(figsize=(max(5.0, 1.2 * len(variants) + 2), 4.0))
    for k, (metric, offset, color) in enumerate(
        (("success", -0.2, "tab:blue"), ("precision", 0.2, "tab:orange"))
    ):
        means, stds, refs = [], [], []
        for v in variants:
            m, s = _agg(v, "test", metric)
            means.append(np.nan if m is None else m)
            stds.append(0.0 if s is None else s)
            p = v.get("paper")
            refs.append(np.nan if not p else p[k])
        ax.bar(x + offset, means, 0.38, yerr=stds, capsize=3, color=color, label=metric.title())
        ax.plot(x + offset, refs, "kx", markersize=7, label="paper" if k == 0 else None)
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("test split, 0-100")
    ax.set_title(results.get("title", results["study"]))
    ax.legend(loc="lower right", fontsize=8)
    ax.set_ylim(0, 100)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


__all__ = ["ablation_layout", "ablation_tables", "plot_ablation"]
