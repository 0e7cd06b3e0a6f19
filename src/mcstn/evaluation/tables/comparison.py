"""Text tables of :class:`~mcstn.evaluation.results.EvaluationResult` s: one result per category
(``table.txt`` of ``mcstn eval``) and several methods side by side (Success / Precision 0-100;
the Mean row / column pools all frames, design §7)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from mcstn.evaluation.results import MEAN, EvaluationResult, check_mode, order_categories
from mcstn.evaluation.tables.render import Table, TableStyle, fmt_pair

# group label as a cell over the group's first column (``Car (31)`` over ``Succ / Prec``)
COMPARISON_STYLE = TableStyle(group_labels="first")


def category_table(
    result: EvaluationResult,
    title: str | None = None,
    method_name: str | None = None,
    mode: str | None = None,
    digits: int = 1,
) -> Table:
    """One row per category plus Mean: ``Category | Frames | Success | Precision`` (Success in
    ``mode``, default the result's primary one), headed ``title — method_name``."""
    mode = check_mode(mode or result.iou_mode)
    body = [
        (
            cat,
            [str(result.num_frames(cat)), f"{result.success(cat, mode):.{digits}f}"]
            + [f"{result.precision(cat):.{digits}f}"],
        )
        for cat in [*result.categories, MEAN]
    ]
    heading = " — ".join(s for s in (title, method_name) if s)
    groups = [("", ["Frames", "Success", "Precision"])]
    return Table(heading, "Category", groups, body, [f"IoU: {mode}", *result.notes])


def comparison_table(
    results: Mapping[str, EvaluationResult],
    categories: Iterable[str] | None = None,
    mode: str | None = None,
    digits: int = 1,
    title: str | None = None,
) -> Table:
    """Methods side by side (see :func:`format_comparison_table`)."""
    if not results:
        raise ValueError("no results to compare")
    names = list(results)
    if categories is None:
        cats = order_categories(c for r in results.values() for c in r.categories)
    else:
        cats = list(categories)
    cats = [c for c in cats if c != MEAN] + [MEAN]
    first = results[names[0]]
    groups, mismatched = [], []
    for cat in cats:
        counts = {r.num_frames(cat) for r in results.values()}
        star = "*" if len(counts) > 1 else ""
        if star:
            mismatched.append(cat)
        groups.append((f"{cat} ({first.num_frames(cat)}){star}", ["Succ / Prec"]))
    body = []
    for name in names:
        res = results[name]
        cells = [
            fmt_pair(res.success(cat, mode or res.iou_mode), res.precision(cat), digits)
            for cat in cats
        ]
        body.append((name, cells))
    modes = sorted({mode or r.iou_mode for r in results.values()})
    notes = [f"IoU: {', '.join(modes)}"]
    if mismatched:
        detail = "; ".join(
            f"{c}: " + ", ".join(f"{n}={results[n].num_frames(c)}" for n in names)
            for c in mismatched
        )
        notes.append(f"* frame counts differ between methods ({detail})")
    result_notes: list[str] = []
    for r in results.values():
        result_notes.extend(n for n in r.notes if n not in result_notes)
    notes.extend(result_notes)
    return Table(title, "Method", groups, body, notes, style=COMPARISON_STYLE)


def format_comparison_table(
    results: Mapping[str, EvaluationResult],
    categories: Iterable[str] | None = None,
    mode: str | None = None,
    digits: int = 1,
    title: str | None = None,
) -> str:
    """Methods side by side: one row per method, one ``Success / Precision`` column per
    category and for Mean; the header shows each category's frame count (from the first
    method; a ``*`` marks categories whose frame counts differ between methods).

    ``mode`` overrides every result's primary IoU mode.
    """
    return comparison_table(results, categories, mode, digits, title).text()


__all__ = ["category_table", "comparison_table", "format_comparison_table"]
