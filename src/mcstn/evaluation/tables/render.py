"""The one result-table type, :class:`Table`: a stub column and column groups, drawn as aligned
text, Markdown or LaTeX; and the value formatting the tables share (Success / Precision 0-100).

A :class:`TableStyle` holds what differs between the project's tables (alignment, where group
labels go, Markdown and LaTeX details); the default style is the paper-layout tables'.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

MISSING = "–"

LATEX_SYMBOLS = {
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
FORMATS = ("text", "markdown", "latex")
GROUP_LABELS = ("centred", "first")


def latex_escape(text: str, symbols: Mapping[str, str] = LATEX_SYMBOLS) -> str:
    """``text`` with LaTeX special characters escaped and a few Unicode symbols as math."""
    return "".join(symbols.get(ch, ch) for ch in str(text))


@dataclass(frozen=True)
class TableStyle:
    """How a :class:`Table` is drawn where the project's tables differ.

    Text: the first ``left_columns`` columns (the stub's included) are left-aligned, the others
    right-aligned. ``group_labels``: ``"centred"`` puts each group's label centred over its
    columns on a line of its own, drawn when some group has a label; ``"first"`` writes it as a
    cell over the group's first column, on a line that is always drawn.
    Markdown: ``markdown_align`` is the rule's cell of the stub and of every other column;
    ``markdown_escape`` writes ``|`` in a cell as ``\\|``; ``note_prefix`` starts each note.
    LaTeX: ``latex_placement`` of the float, ``latex_group_bars`` draws ``|`` between column
    groups, ``latex_symbols`` are the characters replaced in every cell and the caption.
    """

    left_columns: int = 1
    group_labels: str = "centred"
    markdown_align: tuple[str, str] = (":---", "---:")
    markdown_escape: bool = True
    note_prefix: str = "- "
    latex_placement: str = "htbp"
    latex_group_bars: bool = True
    latex_symbols: Mapping[str, str] = field(default_factory=lambda: dict(LATEX_SYMBOLS))

    def __post_init__(self) -> None:
        if self.group_labels not in GROUP_LABELS:
            raise ValueError(f"group_labels must be one of {GROUP_LABELS}")


@dataclass
class Table:
    """A table with one stub column and column groups (``(group label, [sub labels])``; an
    empty group label means plain columns). ``rows``: ``(row label, cells)``; ``rules``: row
    indices after which a horizontal rule is drawn; ``notes``: lines under the table."""

    title: str | None
    stub: str
    groups: list[tuple[str, list[str]]]
    rows: list[tuple[str, list[str]]]
    notes: list[str] = field(default_factory=list)
    rules: set[int] = field(default_factory=set)
    label: str | None = None  # LaTeX \label
    style: TableStyle = field(default_factory=TableStyle)

    @property
    def columns(self) -> int:
        return sum(len(subs) for _, subs in self.groups)

    def _check(self) -> None:
        for name, cells in self.rows:
            if len(cells) != self.columns:
                raise ValueError(f"row {name!r} has {len(cells)} cells, expected {self.columns}")

    def _grouped(self) -> bool:
        return self.style.group_labels == "first" or any(g for g, _ in self.groups)

    def _subs(self) -> list[str]:
        return [s for _, ss in self.groups for s in ss]

    def _first_cells(self) -> list[str]:
        """Each column's cell on the group line of the ``"first"`` style."""
        return [g if k == 0 else "" for g, ss in self.groups for k in range(len(ss))]

    # ------------------------------------------------------------ text
    def _text_widths(self) -> list[int]:
        subs = self._subs()
        heads = self._first_cells() if self.style.group_labels == "first" else [""] * len(subs)
        widths = [max([len(self.stub)] + [len(r[0]) for r in self.rows])]
        widths += [
            max([len(s), len(h)] + [len(r[1][i]) for r in self.rows])
            for i, (s, h) in enumerate(zip(subs, heads))
        ]
        if self.style.group_labels == "centred":
            # widen a group's last column so that its label fits over the span
            col = 1
            for glabel, ss in self.groups:
                span = sum(widths[col : col + len(ss)]) + 3 * (len(ss) - 1)
                if len(glabel) > span:
                    widths[col + len(ss) - 1] += len(glabel) - span
                col += len(ss)
        return widths

    def text_lines(self) -> list[str]:
        """Header line(s), a rule and the rows, aligned (no title, no notes)."""
        self._check()
        widths = self._text_widths()
        left = self.style.left_columns

        def line(cells: Sequence[str]) -> str:
            out = [
                c.ljust(w) if i < left else c.rjust(w)
                for i, (c, w) in enumerate(zip(cells, widths))
            ]
            return " | ".join(out).rstrip()

        lines = []
        if self.style.group_labels == "first":
            lines.append(line([self.stub, *self._first_cells()]))
        elif self._grouped():
            parts, col = [self.stub.ljust(widths[0])], 1
            for glabel, ss in self.groups:
                span = sum(widths[col : col + len(ss)]) + 3 * (len(ss) - 1)
                parts.append(glabel.center(span))
                col += len(ss)
            lines.append(" | ".join(parts).rstrip())
        subs = self._subs()
        lines.append(line(["" if self._grouped() else self.stub, *subs]))
        rule = "-+-".join("-" * w for w in widths)
        lines.append(rule)
        for i, (name, cells) in enumerate(self.rows):
            lines.append(line([name, *cells]))
            if i in self.rules and i + 1 < len(self.rows):
                lines.append(rule)
        return lines

    def text(self) -> str:
        lines = [self.title] if self.title else []
        lines += self.text_lines()
        lines.extend(self.notes)
        return "\n".join(lines)

    # ------------------------------------------------------------ markdown
    def markdown(self) -> str:
        self._check()
        heads = [f"{g} {s}".strip() if g else s for g, ss in self.groups for s in ss]
        escape = self.style.markdown_escape

        def row(cells: Sequence[str]) -> str:
            return "| " + " | ".join(c.replace("|", "\\|") if escape else c for c in cells) + " |"

        stub_align, align = self.style.markdown_align
        lines = [f"**{self.title}**", ""] if self.title else []
        lines.append(row([self.stub, *heads]))
        lines.append("|" + "|".join([stub_align, *[align] * len(heads)]) + "|")
        lines.extend(row([name, *cells]) for name, cells in self.rows)
        if self.notes:
            lines.append("")
            lines.extend(f"{self.style.note_prefix}{n}" for n in self.notes)
        return "\n".join(lines)

    # ------------------------------------------------------------ latex
    def _latex_header(self, esc) -> list[str]:
        subs = [esc(s) for s in self._subs()]
        if not any(g for g, _ in self.groups):
            return [" & ".join([esc(self.stub), *subs]) + " \\\\"]
        cells = [esc(self.stub)]
        for k, (glabel, ss) in enumerate(self.groups):
            bar = "|" if k + 1 < len(self.groups) and self.style.latex_group_bars else ""
            cells.append(f"\\multicolumn{{{len(ss)}}}{{c{bar}}}{{{esc(glabel)}}}")
        return [" & ".join(cells) + " \\\\", " & ".join(["", *subs]) + " \\\\"]

    def latex(self) -> str:
        self._check()

        def esc(text: str) -> str:
            return latex_escape(text, self.style.latex_symbols)

        bar = "|" if self.style.latex_group_bars else ""
        spec = "l" + "".join(bar + "c" * len(ss) for _, ss in self.groups)
        lines = [
            f"\\begin{{table}}[{self.style.latex_placement}]",
            "\\centering",
            f"\\caption{{{esc(self.title or '')}}}",
        ]
        if self.label:
            lines.append(f"\\label{{{self.label}}}")
        lines += [f"\\begin{{tabular}}{{{spec}}}", "\\toprule", *self._latex_header(esc)]
        lines.append("\\midrule")
        for i, (name, cells) in enumerate(self.rows):
            lines.append(" & ".join(esc(c) for c in [name, *cells]) + " \\\\")
            if i in self.rules and i + 1 < len(self.rows):
                lines.append("\\midrule")
        lines += ["\\bottomrule", "\\end{tabular}"]
        if self.notes:
            lines.append("\\par\\smallskip")
            lines.append("{\\footnotesize " + " \\\\\n".join(esc(n) for n in self.notes) + "}")
        lines.append("\\end{table}")
        return "\n".join(lines)


def render(tables: Iterable[Table], fmt: str = "text") -> str:
    """All tables in one document: ``fmt`` = text, markdown or latex."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}")
    return "\n\n".join(getattr(t, fmt)() for t in tables) + "\n"


def aligned_lines(
    header: Sequence[Sequence[str]], body: Sequence[Sequence[str]], align_left: int = 1
) -> list[str]:
    """Header line, rule and body lines of a table given as rows of cells (one header row;
    the first ``align_left`` columns left-aligned, the others right-aligned)."""
    (head,) = header
    rows = [(r[0], list(r[1:])) for r in body]
    style = TableStyle(left_columns=align_left)
    return Table(None, head[0], [("", list(head[1:]))], rows, style=style).text_lines()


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
    """Signed difference of two frame counts (``+3``, ``-6419``) or ``–``."""
    if ours is None or ref is None:
        return MISSING
    return f"{ours - ref:+d}"


def fmt_pair(success: float, precision: float, digits: int = 1) -> str:
    """``"Success / Precision"`` of one cell, e.g. ``"73.6 / 84.7"``."""
    return f"{success:.{digits}f} / {precision:.{digits}f}"


__all__ = [
    "LATEX_SYMBOLS",
    "MISSING",
    "Table",
    "TableStyle",
    "aligned_lines",
    "fmt_count_diff",
    "fmt_diff",
    "fmt_pair",
    "fmt_value",
    "latex_escape",
    "render",
]
