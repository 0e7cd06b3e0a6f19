import pytest

from mcstn.config import ExperimentConfig, ModelConfig, load_experiment, parse_override, to_dict
from mcstn.config.base import from_dict
from mcstn.errors import ConfigError


def test_defaults_are_the_release_numbers():
    cfg = ExperimentConfig()
    assert cfg.model.cell_size == 0.3 and cfg.model.grid_size == 32
    assert cfg.model.search_points == 1024 and cfg.model.template_points == 512
    assert cfg.train.lr == 1e-3 and cfg.train.batch_size == 32 and cfg.train.epochs == 40
    assert cfg.model.loss.deep_supervision_weight == 0.1


def test_file_values_win_over_defaults_and_overrides_win_over_file(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("train:\n  lr: 0.002\n  epochs: 3\nmodel:\n  num_stages: 3\n")
    cfg = load_experiment(path)
    assert cfg.train.lr == 0.002 and cfg.train.epochs == 3 and cfg.model.num_stages == 3
    cfg = load_experiment(path, ["train.lr=5e-4"])
    assert cfg.train.lr == 5e-4 and cfg.train.epochs == 3  # only what was typed changes


def test_base_inheritance(tmp_path):
    (tmp_path / "base.yaml").write_text("train:\n  lr: 0.002\n  epochs: 3\n")
    (tmp_path / "child.yaml").write_text("_base_: base.yaml\ntrain:\n  epochs: 5\n")
    cfg = load_experiment(tmp_path / "child.yaml")
    assert cfg.train.lr == 0.002 and cfg.train.epochs == 5


@pytest.mark.parametrize(
    "text, message",
    [
        ("train:\n  lrr: 1\n", "train.lrr"),
        ("modle:\n  x: 1\n", "modle"),
        ("train:\n  epochs: three\n", "train.epochs"),
        ("train:\n  epochs: 1.5\n", "train.epochs"),
        ("model:\n  cell_size: -0.3\n", "cell_size"),
        ("model:\n  grid_size: 30\n", "grid_size"),
        ("model:\n  num_stages: 5\n", "num_stages"),
        ("model:\n  fusion: three_way\n", "model.fusion"),
        ("model:\n  cube: [1, 2]\n", "model.cube"),
    ],
)
def test_bad_files_name_the_key(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message.replace(".", r"\.")):
        load_experiment(path)


def test_override_parsing():
    assert parse_override("train.lr=5e-4") == (["train", "lr"], 5e-4)
    assert parse_override("model.num_stages=3") == (["model", "num_stages"], 3)
    assert parse_override("train.amp=false") == (["train", "amp"], False)
    assert parse_override("model.cube=[4.8, 4.8, 2.4]")[1] == [4.8, 4.8, 2.4]
    with pytest.raises(ConfigError):
        parse_override("no_equals_sign")
    with pytest.raises(ConfigError, match="train.nope"):
        load_experiment(None, ["train.nope=1"])


def test_round_trip_through_dict():
    cfg = ExperimentConfig()
    cfg.model = ModelConfig(num_stages=3, point_channels=(16, 32), num_heads=4)
    again = from_dict(ExperimentConfig, to_dict(cfg))
    assert again == cfg


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_experiment(tmp_path / "nope.yaml")
