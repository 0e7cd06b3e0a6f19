"""``mcstn model summary`` prints the layer table with parameter count and FLOPs."""

from __future__ import annotations

from mcstn.cli.main import main


def test_model_summary_cli(capsys, tmp_path):
    assert main(["model", "summary"]) == 0
    out = capsys.readouterr().out
    assert "total parameters: 1,966,277" in out
    assert "FLOPs of one forward" in out and "backbone.stages" in out
    cfg = tmp_path / "m.yaml"
    cfg.write_text("model:\n  num_stages: 1\n")
    assert main(["model", "summary", "--config", str(cfg), "--set", "model.fusion=two_way",
                 "--no-flops"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    # 1 stage two-way: encoder + 3 attention modules (181,376 each) + BEV + head
    assert f"total parameters: {17_344 + 3 * 181_376 + 443_136 + 780_293:,}" in out
    assert main(["model", "list"]) == 0
    assert "mcstn_tiny" in capsys.readouterr().out
