"""Every file in configs/ loads; typos are clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from mcstn.config import load_experiment, read_yaml
from mcstn.errors import ConfigError

CONFIGS = sorted((Path(__file__).resolve().parents[2] / "configs").glob("*.yaml"))
EXPECTED = {
    "kitti_car", "kitti_pedestrian", "kitti_van", "kitti_cyclist",
    "nuscenes_car", "nuscenes_pedestrian", "nuscenes_truck", "nuscenes_bicycle",
    "waymo_vehicle", "waymo_pedestrian", "synthetic_car", "synthetic_pedestrian",
    "synthetic_car_base", "synthetic_pedestrian_base", "synthetic_stage2",
    "synthetic_car_mined", "synthetic_car_normalised", "synthetic_car_road",
}  # fmt: skip


def test_all_expected_configs_exist():
    assert EXPECTED <= {p.stem for p in CONFIGS}


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_config_loads(path):
    cfg = load_experiment(path)
    assert cfg.train.out_dir.endswith(path.stem)
    assert cfg.model.search_points == 1024 and cfg.model.template_points == 512
    assert cfg.train.batch_size == 32
    # stage 2 of the shipped weights fine-tunes stage 1 at a lower rate; all else: design §4
    # (synthetic_stage2: the recipe both classes' stage-2 files build on, without weights)
    # stage 2b (synthetic_car_normalised) continues stage 2 under size normalisation and
    # stage 3 (synthetic_car_mined) fine-tunes it on real mined pairs, both at a lower one still;
    # stage 3b (synthetic_car_road) fine-tunes stage 3 on labels from the road up, heights
    # unscaled (design §1.1, §4.11)
    road = path.stem == "synthetic_car_road"
    mined = road or path.stem == "synthetic_car_mined"
    normalised = mined or path.stem == "synthetic_car_normalised"
    finetune = normalised or path.stem in (
        "synthetic_car", "synthetic_pedestrian", "synthetic_stage2"
    )  # fmt: skip
    assert cfg.train.lr == (1e-4 if normalised else 3e-4 if finetune else 1e-3)
    assert bool(cfg.train.init_weights) == (finetune and path.stem != "synthetic_stage2")
    assert bool(cfg.real_pairs.root) == mined
    assert cfg.train.validate_start == normalised  # the starting weights are epoch 0
    assert cfg.model.reference_length == (3.9 if normalised else 0.0)  # design §1.1
    assert cfg.model.scale_height == (not road)
    assert (
        cfg.data.root.endswith("_road") == road
        and str(cfg.real_pairs.root).endswith("_road") == road
    )
    # the jump check (design §3.7) is the shipped car weights' only: chosen on their worlds
    assert cfg.tracker.refinement.jump_m == (0.5 if mined else 0.0)
    # point augmentation is for the simulator's worlds only: the paper's recipes stay as they are
    assert cfg.samples.augment.enabled == finetune
    if path.stem.startswith("kitti_"):
        assert cfg.data.dataset == "kitti" and cfg.train.epochs == 40
        assert cfg.train.lr_step_epochs == 6
        assert cfg.data.category == path.stem.split("_")[1].capitalize()
    if path.stem.startswith("nuscenes_"):
        assert cfg.data.dataset == "nuscenes" and cfg.train.lr_step_epochs == 2
        assert cfg.data.category == path.stem.split("_")[1]
    if path.stem.startswith("waymo_"):
        assert cfg.data.dataset == "waymo"
    if path.stem.startswith("synthetic_"):
        assert cfg.train.epochs < 40


def test_kitti_car_has_spec_numbers():
    cfg = load_experiment(CONFIGS[0].parent / "kitti_car.yaml")
    assert cfg.samples.first_sigma == (0.32, 0.32, 0.22, 0.71)
    assert cfg.samples.other_sigma == (1.0, 1.0, 0.71, 2.24)
    assert cfg.samples.previous_shift == (0.3, 1.5)
    assert cfg.samples.candidates_per_frame == 4 and cfg.samples.min_points == 20
    assert cfg.train.lr_decay == 0.2 and cfg.model.num_stages == 2
    assert cfg.model.loss.deep_supervision_weight == 0.1
    assert (cfg.data.train_split, cfg.data.val_split, cfg.data.test_split) == (
        "train",
        "val",
        "test",
    )


def test_inheritance_only_overrides_what_it_says():
    base, van = (
        read_yaml(CONFIGS[0].parent / "kitti_car.yaml"),
        read_yaml(CONFIGS[0].parent / "kitti_van.yaml"),
    )
    assert van["data"]["category"] == "Van" and van["model"] == base["model"]


def test_typo_in_file_names_the_key(tmp_path):
    (tmp_path / "base.yaml").write_text((CONFIGS[0].parent / "kitti_car.yaml").read_text())
    (tmp_path / "typo.yaml").write_text("_base_: base.yaml\ntrain:\n  epocs: 3\n")
    with pytest.raises(ConfigError, match=r"train\.epocs"):
        load_experiment(tmp_path / "typo.yaml")


def test_typo_in_override_names_the_key():
    with pytest.raises(ConfigError, match=r"samples\.max_redraw"):
        load_experiment(CONFIGS[0].parent / "kitti_car.yaml", ["samples.max_redraw=3"])
