"""Tables in the paper's layout, as plain text, Markdown and LaTeX.

* :func:`ablation_tables` renders an ablation study's ``results.json`` (written by
  :mod:`mcstn.experiments.ablation`) as the paper's Tables IV-VIII: ours on the test split, ours
  on the validation split, the paper's numbers and the difference (ours test - paper).
* :func:`read_eval_dir` + :func:`dataset_tables` gather ``mcstn eval`` output folders into the
  paper's KITTI, nuScenes and Waymo tables (Tables I-III): per class Frames / Success /
  Precision and the Mean, next to the paper's numbers and the difference.

Pooling: a class's Success (Precision) over several tracklets, and the Mean over several
classes, is the frame-weighted average of the parts' values (the curves are averages of
per-frame indicators and the trapezoid rule is linear), so tables can be built from the small
``summary.json`` / ``tracklets.csv`` files without the per-frame data.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from mcstn.errors import MCSTNError
from mcstn.experiments import paper

MISSING = "–"
MEAN = "Mean"


class ReportError(MCSTNError, ValueError):
    """An input folder of ``mcstn report`` is missing or not an evaluation / study folder."""


# --------------------------------------------------------------------------- tables
@dataclass
class Table:
    """A table with one stub column and column groups (``(group label, [sub labels])``; an
    empty group label means plain columns). ``rows``: ``(row label, cells)``; ``rules``: row
    indices after which a horizontal rule is drawn."""

    title: str
    stub: str
    groups: list[tuple[str, list[str]]]
    rows: list[tuple[str, list[str]]]
    notes: list[str] = field(default_factory=list)
    rules: set[int] = field(default_factory=set)
    label: str | None = None  # LaTeX \label

    @property
    def columns(self) -> int:
        return sum(len(subs) for _, subs in self.groups)

    def _check(self) -> None:
        for name, cells in self.rows:
            if len(cells) != self.columns:
                raise ValueError(f"row {name!r} has {len(cells)} cells, expected {self.columns}")

    def _grouped(self) -> bool:
        return any(g for g, _ in self.groups)

    # ------------------------------------------------------------ text
    def text(self) -> str:
        self._check()
        subs = [s for _, ss in self.groups for s in ss]
        widths = [max(len(self.stub), *(len(r[0]) for r in self.rows))]
        widths += [
            max(len(s), *(len(r[1][i]) for r in self.rows)) if self.rows else len(s)
            for i, s in enumerate(subs)
        ]
        # widen a group's last column so that its label fits over the span
        col = 1
        for glabel, ss in self.groups:
            span = sum(widths[col : col + len(ss)]) + 3 * (len(ss) - 1)
            if len(glabel) > span:
                widths[col + len(ss) - 1] += len(glabel) - span
            col += len(ss)

        def line(cells: Sequence[str]) -> str:
            out = [cells[0].ljust(widths[0])]
            out += [c.rjust(w) for c, w in zip(cells[1:], widths[1:])]
            return " | ".join(out).rstrip()

        lines = [self.title] if self.title else []
        if self._grouped():
            parts, col = [self.stub.ljust(widths[0])], 1
            for glabel, ss in self.groups:
                span = sum(widths[col : col + len(ss)]) + 3 * (len(ss) - 1)
                parts.append(glabel.center(span))
                col += len(ss)
            lines.append(" | ".join(parts).rstrip())
            lines.append(line(["", *subs]))
        else:
            lines.append(line([self.stub, *subs]))
        rule = "-+-".join("-" * w for w in widths)
        lines.append(rule)
        for i, (name, cells) in enumerate(self.rows):
            lines.append(line([name, *cells]))
            if i in self.rules and i + 1 < len(self.rows):
                lines.append(rule)
        lines.extend(self.notes)
        return "\n".join(lines)

    # ------------------------------------------------------------ markdown
    def markdown(self) -> str:
        self._check()
        heads = [f"{g} {s}".strip() if g else s for g, ss in self.groups for s in ss]

        def row(cells: Sequence[str]) -> str:
            return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

        lines = [f"**{self.title}**", ""] if self.title else []
        lines.append(row([self.stub, *heads]))
        lines.append("|" + "|".join([":---", *["---:"] * len(heads)]) + "|")
        lines.extend(row([name, *cells]) for name, cells in self.rows)
        if self.notes:
            lines.append("")
            lines.extend(f"- {n}" for n in self.notes)
        return "\n".join(lines)

    # ------------------------------------------------------------ latex
    def latex(self) -> str:
        self._check()
        spec = "l" + "".join("|" + "c" * len(ss) for _, ss in self.groups)
        lines = [
            "\\begin{table}[htbp]",
            "\\centering",
            f"\\caption{{{latex_escape(self.title)}}}",
        ]
        if self.label:
            lines.append(f"\\label{{{self.label}}}")
        lines += [f"\\begin{{tabular}}{{{spec}}}", "\\toprule"]
        if self._grouped():
            cells = [latex_escape(self.stub)]
            for k, (glabel, ss) in enumerate(self.groups):
                bar = "|" if k + 1 < len(self.groups) else ""
                cells.append(f"\\multicolumn{{{len(ss)}}}{{c{bar}}}{{{latex_escape(glabel)}}}")
            lines.append(" & ".join(cells) + " \\\\")
            subs = [latex_escape(s) for _, ss in self.groups for s in ss]
            lines.append(" & ".join(["", *subs]) + " \\\\")
        else:
            subs = [latex_escape(s) for _, ss in self.groups for s in ss]
            lines.append(" & ".join([latex_escape(self.stub), *subs]) + " \\\\")
        lines.append("\\midrule")
        for i, (name, cells) in enumerate(self.rows):
            lines.append(" & ".join(latex_escape(c) for c in [name, *cells]) + " \\\\")
            if i in self.rules and i + 1 < len(self.rows):
                lines.append("\\midrule")
        lines += ["\\bottomrule", "\\end{tabular}"]
        if self.notes:
            lines.append("\\par\\smallskip")
            lines.append(
                "{\\footnotesize " + " \\\\\n".join(latex_escape(n) for n in self.notes) + "}"
            )
        lines.append("\\end{table}")
        return "\n".join(lines)


_LATEX = {
    "\\": "\\textbackslash{}",
    "&": "\\&",
    "%": "\\%",
    "$": "\\$",
    "#": "\\#",
    "_": "\\_",
    "{": "\\{",
    "}": "\\}",
    "~": "\\textasciitilde{}",
    "^": "\\textasciicircum{}",
    "±": "$\\pm$",
    "−": "$-$",
    "–": "--",
    "—": "---",
    "Δ": "$\\Delta$",
    "α": "$\\alpha$",
    "×": "$\\times$",
    "→": "$\\rightarrow$",
    "↔": "$\\leftrightarrow$",
    "≥": "$\\geq$",
    "≤": "$\\leq$",
}


def latex_escape(text: str) -> str:
    """``text`` with LaTeX special characters escaped and a few Unicode symbols as math."""
    return "".join(_LATEX.get(ch, ch) for ch in str(text))


def render(tables: Iterable[Table], fmt: str = "text") -> str:
    """All tables in one document: ``fmt`` = text, markdown or latex."""
    if fmt not in ("text", "markdown", "latex"):
        raise ValueError(f"unknown format {fmt!r}")
    return "\n\n".join(getattr(t, fmt)() for t in tables) + "\n"


# --------------------------------------------------------------------------- numbers
def fmt_value(value: float | None, std: float | None = None, digits: int = 1) -> str:
    """``72.0``, ``72.0 ± 0.4`` (when ``std`` is given) or ``–`` for a missing value."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return MISSING
    if std is None:
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} ± {std:.{digits}f}"


def fmt_diff(ours: float | None, ref: float | None, digits: int = 1) -> str:
    """Signed difference ``ours - ref`` (``+1.2``, ``-0.4``) or ``–``. Rounded values are
    compared (as a reader of both tables would), so the difference of 73.55 vs 73.6 shows as
    what the printed numbers say."""
    if ours is None or ref is None:
        return MISSING
    d = round(round(ours, digits) - round(ref, digits), digits)
    if d == 0:
        d = 0.0  # no "-0.0"
    return f"{d:+.{digits}f}"


def fmt_count_diff(ours: int | None, ref: int | None) -> str:
    if ours is None or ref is None:
        return MISSING
    return f"{ours - ref:+d}"


def pooled(rows: Iterable[Mapping[str, Any]], key: str) -> float | None:
    """Frame-weighted average of ``row[key]`` (the pooled value; see the module docstring)."""
    rows = [r for r in rows if r.get("frames")]
    total = sum(int(r["frames"]) for r in rows)
    if not total:
        return None
    return sum(float(r[key]) * int(r["frames"]) for r in rows) / total


# --------------------------------------------------------------------------- ablations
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


# --------------------------------------------------------------------------- eval folders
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


def _display(cat: str) -> str:
    return cat[:1].upper() + cat[1:]


def _combine(sources: Sequence[EvalSource]) -> dict[str, dict[str, Any]]:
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


def _labels(sources: Sequence[EvalSource]) -> list[str]:
    out: list[str] = []
    for s in sources:
        if s.label not in out:
            out.append(s.label)
    return out


def _common_notes(sources: Sequence[EvalSource]) -> list[str]:
    notes: list[str] = []
    modes = sorted({s.iou_mode for s in sources})
    splits = sorted({s.split for s in sources})
    notes.append(f"IoU: {', '.join(modes)}; split: {', '.join(splits)}")
    for label in _labels(sources):
        parts = [
            f"{s.path} ({', '.join(_display(c) for c in s.categories)})"
            for s in sources
            if s.label == label
        ]
        notes.append(f"{label}: {'; '.join(parts)}")
    return notes


def _mapping_notes(sources: Sequence[EvalSource]) -> list[str]:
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


def class_table(dataset: str, sources: Sequence[EvalSource], digits: int = 1) -> Table:
    """KITTI or nuScenes table: per class Frames / Success / Precision and Mean; rows: the
    paper, each label and its difference to the paper."""
    numbers, frames = paper.dataset_numbers(dataset)
    cats = [c for c in numbers if c != MEAN]
    present = [c for s in sources for c in s.categories]
    cats += [c for c in dict.fromkeys(present) if c not in cats]
    groups = [(_display(c), ["Frames", "Success", "Precision"]) for c in [*cats, MEAN]]

    def paper_cells() -> list[str]:
        out = []
        for c in [*cats, MEAN]:
            p, f = numbers.get(c), frames.get(c)
            out += [
                MISSING if f is None else str(f),
                fmt_value(p[0] if p else None, digits=digits),
                fmt_value(p[1] if p else None, digits=digits),
            ]
        return out

    body = [(paper.METHOD, paper_cells())]
    rules = {0}
    notes = _common_notes(sources)
    for label in _labels(sources):
        rows = _combine([s for s in sources if s.label == label])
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
        body.append((label, line))
        body.append((f"{label} − paper", diff))
        rules.add(len(body) - 1)
        missing = [c for c in numbers if c != MEAN and not ours.get(c)]
        if missing and have:
            notes.append(
                f"{label}: Mean pools {', '.join(_display(c) for c in rows)} only "
                f"(the paper's Mean pools {', '.join(_display(c) for c in numbers if c != MEAN)})"
            )
    if dataset != "kitti":
        notes.extend(_mapping_notes(sources))
    name = {"kitti": "KITTI", "nuscenes": "nuScenes"}.get(dataset, dataset)
    return Table(
        f"{name} — Success / Precision (paper: {paper.METHOD})",
        "Method",
        groups,
        body,
        notes,
        rules,
        label=f"table:{dataset}",
    )


def _waymo_levels(
    source: EvalSource, difficulties: Mapping[str, str] | None
) -> dict[str, dict[str, dict[str, Any]]]:
    """``{class: {Easy|Medium|Hard|Mean: {frames, success, precision}}}`` of one folder."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    tracks = source.tracklets() if difficulties else []
    for cat, row in source.categories.items():
        levels: dict[str, dict[str, Any]] = {MEAN: dict(row)}
        if difficulties:
            for level in paper.WAYMO_LEVELS[:-1]:
                members = [
                    t
                    for t in tracks
                    if t["category"] == cat
                    and str(difficulties.get(t["tracklet_id"], "")).lower() == level.lower()
                ]
                if members:
                    levels[level] = {
                        "frames": sum(t["frames"] for t in members),
                        "success": pooled(members, "success"),
                        "precision": pooled(members, "precision"),
                    }
        out[cat] = levels
    return out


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


def waymo_table(
    sources: Sequence[EvalSource],
    digits: int = 1,
    waymo_root: str | Path | None = None,
) -> Table:
    """Waymo table (paper layout): per class Easy / Medium / Hard / Mean columns; rows Frames,
    Success and Precision of the paper, each label and the difference."""
    cats = list(paper.WAYMO)
    present = [c for s in sources for c in s.categories]
    cats += [c for c in dict.fromkeys(present) if c not in cats]
    levels = list(paper.WAYMO_LEVELS)
    groups = [(_display(c), levels) for c in cats]
    notes = _common_notes(sources)
    ours: dict[str, dict[str, dict[str, dict[str, Any]]]] = {}
    for label in _labels(sources):
        merged: dict[str, dict[str, dict[str, Any]]] = {}
        mine = [s for s in sources if s.label == label]
        _combine(mine)  # a class from one folder only
        for s in mine:
            diffs = find_difficulties(s, waymo_root)
            if diffs is None:
                notes.append(
                    f"{s.path}: no difficulty lists found (meta or LiDAR-SOT tree; "
                    "--waymo-root): Mean only"
                )
            merged.update(_waymo_levels(s, diffs))
        ours[label] = merged

    def cells(kind: str, label: str | None) -> list[str]:
        out = []
        for c in cats:
            for lv in levels:
                p = paper.WAYMO.get(c, {}).get(lv)
                f = paper.WAYMO_FRAMES.get(c, {}).get(lv)
                r = ours[label].get(c, {}).get(lv) if label else None
                if kind == "frames":
                    n = None if r is None else int(r["frames"])
                    out.append(
                        MISSING
                        if (f if label is None else n) is None
                        else str(f if label is None else n)
                    )
                elif kind == "frames_diff":
                    out.append(fmt_count_diff(None if r is None else int(r["frames"]), f))
                else:
                    k = 0 if kind.startswith("success") else 1
                    value = None if r is None else float(r["success" if k == 0 else "precision"])
                    ref = p[k] if p else None
                    if kind.endswith("_diff"):
                        out.append(fmt_diff(value, ref, digits))
                    else:
                        out.append(fmt_value(ref if label is None else value, digits=digits))
        return out

    body: list[tuple[str, list[str]]] = []
    rules: set[int] = set()
    labels = list(ours)
    for kind, name in (("frames", "Frames"), ("success", "Success"), ("precision", "Precision")):
        body.append((f"{name}: {paper.METHOD}", cells(kind, None)))
        for label in labels:
            body.append((f"{name}: {label}", cells(kind, label)))
            body.append((f"{name}: {label} − paper", cells(f"{kind}_diff", label)))
        rules.add(len(body) - 1)
    notes.append("Mean = all frames of the class pooled (frame-weighted)")
    notes.extend(_mapping_notes(sources))
    return Table(
        f"Waymo LiDAR-SOT — Success / Precision (paper: {paper.METHOD})",
        "Row",
        groups,
        body,
        notes,
        rules,
        label="table:waymo",
    )


def dataset_tables(
    sources: Sequence[EvalSource], digits: int = 1, waymo_root: str | Path | None = None
) -> list[Table]:
    """One table per dataset present (KITTI, nuScenes, Waymo order)."""
    tables = []
    for dataset in ("kitti", "nuscenes", "waymo"):
        mine = [s for s in sources if s.dataset == dataset]
        if not mine:
            continue
        if dataset == "waymo":
            tables.append(waymo_table(mine, digits, waymo_root))
        else:
            tables.append(class_table(dataset, mine, digits))
    unknown = sorted({s.dataset for s in sources} - {"kitti", "nuscenes", "waymo"})
    if unknown:
        raise ReportError(f"the paper has no table for dataset(s) {', '.join(unknown)}")
    return tables


__all__ = [
    "EvalSource",
    "ReportError",
    "Table",
    "ablation_layout",
    "ablation_tables",
    "class_table",
    "dataset_tables",
    "find_difficulties",
    "fmt_diff",
    "fmt_value",
    "latex_escape",
    "plot_ablation",
    "pooled",
    "read_eval_dir",
    "render",
    "waymo_table",
]
