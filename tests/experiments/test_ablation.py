"""Ablation studies: variant lists and configs, a study end to end on a tiny synthetic world,
resume of finished and half-trained runs, several seeds, parallel workers."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mcstn.cli.main import main
from mcstn.config import load_experiment, save_config
from mcstn.evaluation.tables import paper_numbers as paper
from mcstn.evaluation.tables.ablation import ablation_tables
from mcstn.experiments.ablation import (
    STUDIES,
    Study,
    get_study,
    is_finished,
    plan_jobs,
    run_study,
)

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "configs"


def tiny_overrides(root: Path) -> list[str]:
    """A tiny model and a budget of two training steps per run on the tiny world."""
    return [
        "model.point_channels=[16, 32]",
        "model.num_heads=4",
        "model.search_points=128",
        "model.template_points=64",
        f"data.root={root}",
        "data.train_split='0'",
        "data.val_split='1'",
        "data.test_split='2'",
        "samples.candidates_per_frame=2",
        "train.batch_size=4",
        "train.epochs=1",
        "train.max_steps_per_epoch=2",
        "train.threads=1",
        "train.workers=0",
        "train.val_tracklets=1",
        "train.val_samples=8",
        "train.checkpoint_every_steps=null",
        "train.log_every_s=1000",
    ]


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    """Scenes 0 (train), 1 (val), 2 (test) of a small simulated world, 6 frames each."""
    from mcstn.simulator import LidarSensor, generate_world

    root = tmp_path_factory.mktemp("ablation_world")
    generate_world(
        root, scenes=3, frames=6, seed=1, classes=("Car",), sensor=LidarSensor(n_azimuth=300)
    )
    return root


@pytest.fixture(scope="module")
def base_file(world, tmp_path_factory) -> Path:
    """The tiny base config as a YAML file (what ``--base-config`` reads)."""
    cfg = load_experiment(CONFIGS / "synthetic_car_base.yaml", tiny_overrides(world))
    path = tmp_path_factory.mktemp("ablation_cfg") / "base.yaml"
    save_config(cfg, path)
    return path


@pytest.fixture
def count_training(monkeypatch):
    """Counts calls of the trainer entry point used by the study runner."""
    import mcstn.training.trainer as trainer

    calls: list[str] = []
    real = trainer.train

    def counting(cfg, *args, **kwargs):
        calls.append(cfg.train.out_dir)
        return real(cfg, *args, **kwargs)

    monkeypatch.setattr(trainer, "train", counting)
    return calls


# ------------------------------------------------------------------ variants (no training)
def test_every_study_generates_the_papers_variants(tmp_path):
    base = load_experiment(CONFIGS / "kitti_car.yaml")
    expected = {
        "stages": ["stages_1", "stages_2", "stages_3", "stages_4"],
        "alpha": ["alpha_0", "alpha_0.1", "alpha_0.2", "alpha_0.3"],
        "correlation": [f"{k}_s{n}" for n in (2, 3, 4) for k in ("single", "multi")],
        "fusion": [f"{k}_s{n}" for n in (2, 3, 4) for k in ("one_way", "two_way")],
        "dense": ["dense_none", "dense_stages", "dense_stages_localization"],
    }
    assert sorted(STUDIES) == sorted(expected)
    for name, variants in expected.items():
        study = get_study(name)
        assert [v.name for v in study.variants] == variants
        assert set(paper.ABLATIONS[name]) == set(variants)  # paper numbers for every variant
        jobs = plan_jobs(study, base, tmp_path / name, seeds=2)
        assert [j.key for j in jobs] == [f"{v}/seed{k}" for v in variants for k in (0, 1)]
        for job in jobs:
            assert job.out_dir == tmp_path / name / job.variant.name / f"seed{job.seed_index}"
            assert job.config.train.seed == base.train.seed + job.seed_index
            assert job.config.tracker.seed == base.tracker.seed + job.seed_index
            assert job.config.data.cache_dir == str(tmp_path / name / "cache")

    def model_of(study, variant):
        job = next(
            j
            for j in plan_jobs(get_study(study), base, tmp_path, 1)
            if j.key.startswith(variant + "/")
        )
        return job.config.model

    for n in (1, 2, 3, 4):
        m = model_of("stages", f"stages_{n}")
        assert (m.num_stages, m.loss.deep_supervision_weight) == (n, 0.1)
    for a in (0.0, 0.1, 0.2, 0.3):
        m = model_of("alpha", f"alpha_{a:g}")
        assert (m.num_stages, m.loss.deep_supervision_weight) == (2, a)
    for n in (2, 3, 4):
        for kind in ("single", "multi"):
            m = model_of("correlation", f"{kind}_s{n}")
            # no deep supervision in either column (the paper, for fairness)
            assert (m.num_stages, m.correlation, m.loss.deep_supervision_weight) == (n, kind, 0.0)
        for kind in ("one_way", "two_way"):
            m = model_of("fusion", f"{kind}_s{n}")
            assert (m.num_stages, m.fusion, m.loss.deep_supervision_weight) == (n, kind, 0.1)
    for kind in ("none", "stages", "stages_localization"):
        m = model_of("dense", f"dense_{kind}")
        assert (m.dense, m.num_stages, m.fusion, m.correlation) == (kind, 2, "one_way", "multi")


def test_cli_dry_run_lists_runs(base_file, tmp_path, capsys):
    rc = main(
        ["ablate", "--study", "correlation", "--base-config", str(base_file), "--out",
         str(tmp_path / "c"), "--seeds", "2", "--dry-run"]
    )  # fmt: skip
    lines = capsys.readouterr().out.strip().splitlines()
    assert rc == 0 and len(lines) == 12
    assert lines[0].startswith("single_s2/seed0: to run;")
    assert "num_stages 4 correlation multi" in lines[-1] and "seed 1" in lines[-1]
    assert not (tmp_path / "c").exists()  # nothing trained nor written


def test_unknown_study_and_bad_seeds(base_file, tmp_path):
    base = load_experiment(base_file)
    with pytest.raises(Exception, match="unknown study"):
        get_study("nope")
    with pytest.raises(Exception, match="seeds"):
        plan_jobs(get_study("dense"), base, tmp_path, seeds=0)


# ------------------------------------------------------------------ end to end
def _table_rows(text: str) -> list[list[str]]:
    lines = text.splitlines()
    rule = next(i for i, line in enumerate(lines) if set(line) <= {"-", "+"})
    rows = []
    for line in lines[rule + 1 :]:
        if " | " not in line:
            break
        rows.append([c.strip() for c in line.split(" | ")])
    return rows


def test_dense_study_end_to_end_two_seeds_and_resume(base_file, tmp_path, capsys, count_training):
    out = tmp_path / "dense"
    args = ["ablate", "--study", "dense", "--base-config", str(base_file), "--out", str(out),
            "--seeds", "2", "--quiet"]  # fmt: skip
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "runs: 6 trained" in printed
    assert len(count_training) == 6
    variants = ["dense_none", "dense_stages", "dense_stages_localization"]
    for v in variants:
        for k in (0, 1):
            run = out / v / f"seed{k}"
            assert is_finished(run)
            for name in ("config.yaml", "metrics.csv", "last.pt"):
                assert (run / name).is_file()
            saved = load_experiment(run / "config.yaml")  # the variant's own config
            assert saved.model.dense == v.removeprefix("dense_")
            assert saved.train.seed == k and saved.train.out_dir == str(run)
            for split in ("val", "test"):
                summary = json.loads((run / f"eval_{split}" / "summary.json").read_text())
                assert summary["summary"]["categories"]["Mean"]["frames"] > 0
    results = json.loads((out / "results.json").read_text())
    assert results["study"] == "dense" and results["seeds"] == 2
    assert [v["name"] for v in results["variants"]] == variants
    for v in results["variants"]:
        assert [r["seed_index"] for r in v["runs"]] == [0, 1]
        assert v["paper"] == list(paper.ABLATIONS["dense"][v["name"]])
        for split in ("val", "test"):
            for metric in ("success", "precision"):
                agg = v[split][metric]
                vals = [r[split][metric] for r in v["runs"]]
                assert agg["n"] == 2 and agg["values"] == vals
                mean = sum(vals) / 2
                assert agg["mean"] == pytest.approx(mean)
                assert agg["std"] == pytest.approx(abs(vals[0] - vals[1]) / 2**0.5)  # sample std
    # the table in the paper's layout: every row filled, mean ± std
    text = (out / "table.txt").read_text()
    tables = text.split("\n\n")
    assert tables[0].startswith("Dense connection — ours, test split")
    rows = _table_rows(tables[0])
    assert [r[0] for r in rows] == ["No dense", "Stages only", "Stages+Localization"]
    for r, v in zip(rows, results["variants"]):
        s, p = v["test"]["success"], v["test"]["precision"]
        assert r[1] == f"{s['mean']:.1f} ± {s['std']:.1f}"
        assert r[2] == f"{p['mean']:.1f} ± {p['std']:.1f}"
    paper_rows = _table_rows(tables[2])
    assert paper_rows == [["No dense", "71.4", "82.8"], ["Stages only", "72.5", "83.4"],
                          ["Stages+Localization", "73.6", "84.7"]]  # fmt: skip
    assert "–" not in tables[0] and "–" not in tables[1]
    assert (out / "table.md").read_text().count("| No dense |") == 4
    assert "\\begin{tabular}{l|cc}" in (out / "table.tex").read_text()
    assert (out / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # resume: nothing is trained again, no run is touched
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/seed*/*.pt")}
    assert len(stamps) >= 6
    count_training.clear()
    assert main(args) == 0
    assert "runs: 6 finished" in capsys.readouterr().out
    assert count_training == []
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/seed*/*.pt")} == stamps
    # one more seed: only the new runs train
    assert main([*args[:-3], "--seeds", "3", "--quiet"]) == 0
    assert "runs: 6 finished, 3 trained" in capsys.readouterr().out
    assert sorted(Path(p).name for p in count_training) == ["seed2"] * 3


class Crash(RuntimeError):
    pass


def test_interrupted_study_resumes_without_retraining(base_file, tmp_path, count_training):
    base = load_experiment(
        base_file, ["train.max_steps_per_epoch=3", "train.checkpoint_every_steps=1"]
    )
    study = get_study("alpha")
    out = tmp_path / "alpha"

    def crash_second_variant(job, step, loss):
        if job.variant.name == "alpha_0.1" and step == 2:
            raise Crash("simulated crash")

    first = run_study(study, base, out, on_step=crash_second_variant, quiet=True)
    assert first.statuses() == {
        "alpha_0/seed0": "trained",
        "alpha_0.1/seed0": "failed",
        "alpha_0.2/seed0": "trained",
        "alpha_0.3/seed0": "trained",
    }
    assert "simulated crash" in first.failures[0]["error"]
    half = out / "alpha_0.1" / "seed0"
    assert (half / "last.pt").is_file() and not is_finished(half)
    table = ablation_tables(first.results)[0].text()
    assert "not finished: alpha_0.1" in table
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("alpha_0.[23]/seed0/last.pt")}
    stamps[out / "alpha_0" / "seed0" / "last.pt"] = (
        (out / "alpha_0/seed0/last.pt").stat().st_mtime_ns
    )

    count_training.clear()
    second = run_study(study, base, out, quiet=True)
    assert second.failures == []
    assert second.statuses() == {
        "alpha_0/seed0": "finished",
        "alpha_0.1/seed0": "resumed",
        "alpha_0.2/seed0": "finished",
        "alpha_0.3/seed0": "finished",
    }
    assert count_training == [str(half)]
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    # the resumed run continued from its checkpoint: the step log holds steps 1..3 once each
    steps = [int(line.split(",")[0]) for line in (half / "steps.csv").read_text().splitlines()[1:]]
    assert steps == [1, 2, 3]
    assert "resumed from" in (half / "ablate.log").read_text()
    rows = _table_rows(ablation_tables(second.results)[0].text())
    assert [r[0] for r in rows] == ["0", "0.1", "0.2", "0.3"]
    assert all(c != "–" for r in rows for c in r)
    # a changed base config is refused instead of being mixed with the old runs
    changed = load_experiment(base_file, ["train.max_steps_per_epoch=3", "train.lr=0.5"])
    again = run_study(study, changed, out, quiet=True)
    assert len(again.failures) == 4 and "train.lr" in again.failures[0]["error"]


def test_parallel_workers_match_sequential(base_file, tmp_path):
    base = load_experiment(base_file)
    fusion = get_study("fusion")
    small = Study("fusion", fusion.title, fusion.row_header, fusion.variants[:2])
    seq = run_study(small, base, tmp_path / "seq", quiet=True)
    par = run_study(small, base, tmp_path / "par", workers=2, quiet=True)
    assert seq.failures == [] and par.failures == []
    assert set(par.statuses().values()) == {"trained"}
    for a, b in zip(seq.records, par.records):
        assert a["variant"] == b["variant"]
        for split in ("val", "test"):
            assert a[split]["success"] == pytest.approx(b[split]["success"])
            assert a[split]["precision"] == pytest.approx(b[split]["precision"])
    rows = _table_rows(ablation_tables(par.results)[0].text())
    assert rows[0][0] == "2" and "–" not in rows[0]  # other stages were not in this study


@pytest.mark.parametrize("study", ["stages", "fusion", "correlation"])
def test_other_studies_end_to_end(study, base_file, tmp_path, count_training):
    """Every study trains and evaluates each of its variants and fills every table row."""
    out = tmp_path / study
    assert main(["ablate", "--study", study, "--base-config", str(base_file), "--out", str(out),
                 "--quiet"]) == 0  # fmt: skip
    results = json.loads((out / "results.json").read_text())
    names = [v["name"] for v in results["variants"]]
    assert names == [v.name for v in get_study(study).variants]
    assert len(count_training) == len(names)
    for v in results["variants"]:
        for split in ("val", "test"):
            assert v[split]["success"]["n"] == 1
            assert 0.0 <= v[split]["success"]["mean"] <= 100.0
    table = (out / "table.txt").read_text().split("\n\n")[0]
    assert "–" not in table  # no empty cell
    assert len(_table_rows(table)) >= 1
