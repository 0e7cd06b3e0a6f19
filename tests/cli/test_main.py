"""The mcstn command sets the process up for speed before it runs a subcommand."""

from __future__ import annotations

from mcstn.cli import main as cli


def test_every_subcommand_runs_with_freed_memory_retained(monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(cli, "retain_freed_memory", lambda: calls.append("retain") or True)
    assert cli.main(["model", "list"]) == 0
    assert calls == ["retain"]
    assert "mcstn" in capsys.readouterr().out
