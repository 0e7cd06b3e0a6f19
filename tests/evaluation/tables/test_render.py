"""The one table type: text layouts, Markdown / LaTeX styles and the value formatting."""

from __future__ import annotations

import pytest

from mcstn.evaluation.tables.render import (
    Table,
    TableStyle,
    aligned_lines,
    fmt_diff,
    latex_escape,
    render,
)


def test_formatting_helpers():
    assert fmt_diff(44.2857, 64.6) == "-20.3"
    assert fmt_diff(64.6, 64.6) == "+0.0"
    assert fmt_diff(None, 64.6) == "–"
    assert latex_escape("a_b & 1 ± 2 − Δ → ↔ 5%") == (
        "a\\_b \\& 1 $\\pm$ 2 $-$ $\\Delta$ $\\rightarrow$ $\\leftrightarrow$ 5\\%"
    )
    with pytest.raises(ValueError, match="cells"):
        Table("t", "x", [("", ["a", "b"])], [("r", ["1"])]).text()


def test_text_centres_group_labels_and_draws_rules():
    table = Table(
        "T",
        "Stub",
        [("Group label", ["a", "b"]), ("", ["c"])],
        [("r1", ["1", "22", "3"]), ("r2", ["4", "5", "6"])],
        notes=["n"],
        rules={0},
    )
    assert table.text().splitlines() == [
        "T",
        "Stub | Group label |",
        "     | a |       b | c",
        "-----+---+---------+--",
        "r1   | 1 |      22 | 3",
        "-----+---+---------+--",
        "r2   | 4 |       5 | 6",
        "n",
    ]
    assert render([table, table]).count("\n\n") == 1 and render([table]).endswith("\n")
    with pytest.raises(ValueError, match="format"):
        render([table], "html")


def test_group_labels_as_first_cells_and_aligned_lines():
    style = TableStyle(group_labels="first")
    groups = [("Car (31)*", ["Succ / Prec"]), ("Mean (2)", ["S"])]
    table = Table(None, "Method", groups, [("A", ["1.0 / 2.0", "3"])], style=style)
    assert table.text().splitlines() == [
        "Method |   Car (31)* | Mean (2)",
        "       | Succ / Prec |        S",
        "-------+-------------+---------",
        "A      |   1.0 / 2.0 |        3",
    ]
    lines = aligned_lines(
        [["Class", "Start", "N"]],
        [["Car", "true box", "3"], ["Pedestrian", "displaced", "12"]],
        align_left=2,
    )
    assert lines == [
        "Class      | Start     |  N",
        "-----------+-----------+---",
        "Car        | true box  |  3",
        "Pedestrian | displaced | 12",
    ]
    with pytest.raises(ValueError, match="group_labels"):
        TableStyle(group_labels="left")


def test_markdown_and_latex_styles():
    rows = [("a|b", ["1 ± 2", "x_y – z"])]
    paper = Table("Cap", "M", [("G", ["s", "p"])], rows, notes=["n"], label="table:t")
    assert paper.markdown().splitlines() == [
        "**Cap**",
        "",
        "| M | G s | G p |",
        "|:---|---:|---:|",
        "| a\\|b | 1 ± 2 | x_y – z |",
        "",
        "- n",
    ]
    latex = paper.latex()
    assert latex.startswith("\\begin{table}[htbp]\n\\centering\n\\caption{Cap}\n\\label{table:t}")
    assert "\\begin{tabular}{l|cc}" in latex and "\\multicolumn{2}{c}{G} \\\\" in latex
    assert "a|b & 1 $\\pm$ 2 & x\\_y -- z \\\\" in latex
    assert "{\\footnotesize n}" in latex
    plain = TableStyle(
        markdown_align=("---", ":-:"),
        markdown_escape=False,
        note_prefix="",
        latex_placement="t",
        latex_group_bars=False,
        latex_symbols={"±": "$\\pm$"},
    )
    table = Table("Cap", "M", [("", ["s", "p"])], rows, ["n"], style=plain)
    assert table.markdown().splitlines()[2:] == [
        "| M | s | p |",
        "|---|:-:|:-:|",
        "| a|b | 1 ± 2 | x_y – z |",
        "",
        "n",
    ]
    latex = table.latex()
    assert latex.startswith("\\begin{table}[t]") and "\\begin{tabular}{lcc}" in latex
    assert "M & s & p \\\\" in latex and "a|b & 1 $\\pm$ 2 & x_y – z \\\\" in latex
