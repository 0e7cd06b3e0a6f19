"""``mcstn report``: the paper's KITTI / nuScenes / Waymo (and ablation) tables from
``mcstn eval`` (and ``mcstn ablate``) output folders, next to the paper's numbers."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "report",
        help="paper-layout tables from eval / ablate folders",
        description=(
            "Gather mcstn eval output folders (summary.json + config.yaml) into the paper's "
            "KITTI, nuScenes and Waymo tables, side by side with the paper's numbers and the "
            "difference. Folders of one label (default 'Ours') are combined class by class; "
            "write LABEL=DIR to compare several runs. An mcstn ablate folder adds its study "
            "tables. Text goes to stdout."
        ),
    )
    p.add_argument("dirs", nargs="+", metavar="[LABEL=]DIR")
    p.add_argument("--out", default=None, metavar="FILE.md", help="write the tables as Markdown")
    p.add_argument("--latex", default=None, metavar="FILE.tex", help="write the tables as LaTeX")
    p.add_argument(
        "--waymo-root", default=None, help="LiDAR-SOT tree for the difficulty lists (Waymo)"
    )
    p.add_argument("--digits", type=int, default=1)
    p.set_defaults(func=run)


def parse_dir(text: str, default_label: str = "Ours") -> tuple[str, Path]:
    """``DIR`` or ``LABEL=DIR`` (an existing path wins over the split)."""
    if Path(text).exists() or "=" not in text:
        return default_label, Path(text)
    label, _, path = text.partition("=")
    return label, Path(path)


def build_tables(dirs: list[str], digits: int = 1, waymo_root: str | None = None) -> list:
    from mcstn.evaluation.tables.ablation import ablation_tables
    from mcstn.evaluation.tables.eval_dirs import ReportError, read_eval_dir
    from mcstn.evaluation.tables.paper_layout import dataset_tables

    sources, tables = [], []
    for text in dirs:
        label, path = parse_dir(text)
        if not path.is_dir():
            raise ReportError(f"{path}: no such folder")
        results = path / "results.json"
        if results.is_file() and not (path / "summary.json").is_file():
            data = json.loads(results.read_text())
            if "study" not in data:
                raise ReportError(f"{results}: not an mcstn ablate results file")
            tables.extend(ablation_tables(data, digits))
            continue
        sources.append(read_eval_dir(path, label))
    return dataset_tables(sources, digits, waymo_root) + tables


def run(args: argparse.Namespace) -> int:
    from mcstn.evaluation.tables.render import render

    tables = build_tables(args.dirs, args.digits, args.waymo_root)
    print(render(tables, "text"), end="")
    for path, fmt in ((args.out, "markdown"), (args.latex, "latex")):
        if path:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            Path(path).write_text(render(tables, fmt))
            print(f"wrote {path}")
    return 0
