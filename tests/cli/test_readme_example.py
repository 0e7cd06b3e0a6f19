"""The README's "Track your own data" example stays true: its commands run as written on a
small world of the demo's layout, print lines of the shape it shows, and write the CSV
columns it names (the numbers of the full-size demo world are the README's own)."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from mcstn.cli.main import main

README = Path(__file__).resolve().parents[2] / "README.md"


def _example() -> tuple[list[list[str]], list[str], str]:
    """The README example's commands (argv after ``mcstn``), the lines it shows them print,
    and the CSV columns it names."""
    text = README.read_text()
    start = text.index("first boxes from its labels:")
    block = text[start:].split("```bash\n", 1)[1].split("```", 1)[0]
    commands, printed, current = [], [], None
    for line in block.splitlines():
        if line.startswith("$ "):
            current = line[2:].rstrip("\\").strip()
            if not line.endswith("\\"):
                commands.append(current)
                current = None
        elif current is not None:
            current += " " + line.rstrip("\\").strip()
            if not line.endswith("\\"):
                commands.append(current)
                current = None
        else:
            printed.append(line)
    columns = re.search(r"the columns: `([a-z_,]+)`", text[start:]).group(1)
    argvs = [shlex.split(c)[1:] for c in commands if c.startswith("mcstn ")]
    return argvs, printed, columns


@pytest.mark.slow
def test_the_readme_track_example_runs_as_written(tmp_path, monkeypatch, capsys):
    from mcstn.simulator import LidarSensor, generate_world

    argvs, printed, columns = _example()
    assert [argv[:2] for argv in argvs] == [["data", "first-boxes"], ["track", "--scans"]]
    world = tmp_path / "demo_out" / "world"  # where make demo writes its world
    generate_world(world, scenes=1, frames=5, seed=20261213, sensor=LidarSensor(n_azimuth=400))
    monkeypatch.chdir(tmp_path)
    for argv in argvs:
        assert main(argv) == 0
    out = capsys.readouterr().out.splitlines()
    for line in (printed[0], printed[1]):  # first-boxes' and track's summary lines
        pattern = re.compile(_numbers_free(line))
        assert any(pattern.fullmatch(o) for o in out), (line, out)
    rows = (tmp_path / "tracks.csv").read_text().splitlines()
    assert rows[0] == columns
    assert len(printed[-1].split(",")) == len(columns.split(","))  # the row shown


def _numbers_free(line: str) -> str:
    """``line`` as a regular expression in which every number may be any number."""
    parts = re.split(r"(\d+(?:\.\d+)?)", line)
    pattern = "".join(r"\d+(?:\.\d+)?" if k % 2 else re.escape(p) for k, p in enumerate(parts))
    return pattern.replace("thread", "threads?")  # 1 thread, 2 threads
