"""The wheel ships the configs and the weights: built from the sources, unpacked onto a clean
folder and imported (PYTHONPATH = that folder only) from a folder outside the checkout."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

CHECK = """
import sys
from pathlib import Path

import mcstn
from mcstn.cli.main import main
from mcstn.config import load_experiment
from mcstn.errors import ConfigError
from mcstn.model.checkpoints import load_network

site = Path(sys.argv[1]).resolve()
assert Path(mcstn.__file__).resolve().is_relative_to(site), mcstn.__file__
cfg = load_experiment("kitti_van")  # a shipped config with a _base_
assert cfg.data.category == "Van" and cfg.model.num_stages == 2, cfg
model, net_cfg = load_network("synthetic-car")
assert net_cfg.data.category == "Car" and sum(p.numel() for p in model.parameters()) > 0
try:
    load_experiment("kitti_bus")
except ConfigError as exc:
    assert "kitti_car" in str(exc), exc
else:
    raise AssertionError("an unknown config name loaded")
assert main(["model", "summary", "--config", "kitti_car", "--no-flops"]) == 0
print("wheel ok")
"""


def _build_wheel(tmp_path: Path) -> Path:
    """``pip wheel`` of a copy of the sources (the checkout stays free of build files)."""
    source = tmp_path / "source"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, source / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    shutil.copytree(REPO / "src", source / "src", ignore=ignore)
    dist = tmp_path / "dist"
    command = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation"]
    command += ["--no-index", "-q", "-w", str(dist), str(source)]
    subprocess.run(command, check=True, cwd=tmp_path, capture_output=True, timeout=300)
    (wheel,) = dist.glob("mcstn-*.whl")
    return wheel


@pytest.mark.slow
def test_wheel_ships_configs_and_weights(tmp_path):
    pytest.importorskip("setuptools")
    wheel = _build_wheel(tmp_path)
    names = zipfile.ZipFile(wheel).namelist()
    shipped = sorted(p.name for p in (REPO / "src" / "mcstn" / "configs").glob("*.yaml"))
    assert sorted(Path(n).name for n in names if n.startswith("mcstn/configs/")) == shipped
    assert "mcstn/weights/synthetic-car.pt" in names
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(site)
    done = subprocess.run(
        [sys.executable, "-c", CHECK, str(site)],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "wheel ok" in done.stdout
