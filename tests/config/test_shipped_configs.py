"""The configs shipped inside the package: ``--config NAME`` by stem from any folder, paths
still work, the repository's ``configs/`` is a link to the package's folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from mcstn.cli.main import main
from mcstn.config import SHIPPED_CONFIG_DIR, load_experiment, resolve_config, shipped_configs
from mcstn.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]


def test_the_repository_configs_folder_is_the_packages():
    assert SHIPPED_CONFIG_DIR == REPO / "src" / "mcstn" / "configs"
    assert (REPO / "configs").is_symlink()
    assert (REPO / "configs").resolve() == SHIPPED_CONFIG_DIR.resolve()
    assert {"kitti_car", "synthetic_car", "waymo_vehicle"} <= set(shipped_configs())


def test_a_name_finds_the_shipped_config_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve_config("kitti_car") == SHIPPED_CONFIG_DIR / "kitti_car.yaml"
    assert resolve_config("kitti_car.yaml") == SHIPPED_CONFIG_DIR / "kitti_car.yaml"
    by_name = load_experiment("kitti_van", ["train.epochs=3"])
    by_path = load_experiment(REPO / "configs" / "kitti_van.yaml", ["train.epochs=3"])
    assert by_name == by_path  # its _base_ (kitti_car.yaml) resolves next to it
    assert by_name.data.category == "Van" and by_name.train.epochs == 3
    assert load_experiment("synthetic_pedestrian").data.category == "Pedestrian"  # 3 levels


def test_a_file_of_the_same_name_wins_over_the_shipped_one(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "kitti_car.yaml").write_text("train:\n  epochs: 7\n")
    assert load_experiment("kitti_car.yaml").train.epochs == 7  # the file here
    assert load_experiment("kitti_car").train.epochs == 40  # no file "kitti_car": shipped


def test_an_unknown_name_lists_the_shipped_names(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match="not found: kitti_bus.*shipped: .*kitti_car"):
        load_experiment("kitti_bus")
    with pytest.raises(ConfigError, match="not found: sub/kitti_car.yaml"):
        load_experiment("sub/kitti_car.yaml")  # a path is a path: no shipped fallback


def test_cli_model_summary_by_config_name(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["model", "summary", "--config", "kitti_car", "--no-flops"]) == 0
    assert "total parameters: 1,966,277" in capsys.readouterr().out
    assert main(["model", "summary", "--config", "nope", "--no-flops"]) == 1
    assert "synthetic_car_base" in capsys.readouterr().err
