"""One configuration system: typed dataclasses loaded strictly from YAML, plus overrides."""

from mcstn.config.base import (
    from_dict,
    load_config,
    merge_overrides,
    parse_override,
    read_yaml,
    save_config,
    to_dict,
)
from mcstn.config.schema import (
    DataConfig,
    EvalConfig,
    ExperimentConfig,
    LossConfig,
    ModelConfig,
    SampleConfig,
    TrackerConfig,
    TrainConfig,
)


def load_experiment(path=None, overrides=()) -> ExperimentConfig:
    """Load an :class:`ExperimentConfig` from a YAML file (or defaults) plus overrides."""
    return load_config(ExperimentConfig, path, list(overrides))


__all__ = [
    "DataConfig",
    "EvalConfig",
    "ExperimentConfig",
    "LossConfig",
    "ModelConfig",
    "SampleConfig",
    "TrackerConfig",
    "TrainConfig",
    "from_dict",
    "load_config",
    "load_experiment",
    "merge_overrides",
    "parse_override",
    "read_yaml",
    "save_config",
    "to_dict",
]
