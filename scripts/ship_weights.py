"""Copy a trained checkpoint into the package as shipped fp16 weights and register its name.

    python scripts/ship_weights.py runs/synthetic_car/best.pt synthetic-car \
        [--config synthetic_car] [--set model.scale_height=false]

Writes ``src/mcstn/weights/<name>.pt`` and its entry in ``src/mcstn/weights/models.json``. The
entry's ``config`` names the shipped config whose tracker section holds the weights'
test-time defaults (design §3.2): ``--config``, else the one the entry named before, which is
kept. ``--set model.FIELD=VALUE`` (a test-time model field, design §1.1) goes into the entry's
``model`` defaults, which are applied when the shipped weights are loaded, as the config's
tracker section is; without it the entry's previous ones are kept.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import yaml

from mcstn.config import shipped_configs
from mcstn.errors import ConfigError
from mcstn.model.checkpoints import (
    TEST_TIME_MODEL_FIELDS,
    export_weights,
    load_checkpoint,
    test_time_model_overrides,
    trained_epoch_and_best,
)

WEIGHTS = Path(__file__).resolve().parents[1] / "src" / "mcstn" / "weights"


def parse_model_defaults(items: list[str]) -> dict:
    """``["model.scale_height=false"]`` -> ``{"scale_height": False}``; test-time fields only
    (checked as the entry is read back, :func:`test_time_model_overrides`)."""
    defaults = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.startswith("model."):
            raise SystemExit(f"--set {item}: expected model.FIELD=VALUE")
        defaults[key.removeprefix("model.")] = yaml.safe_load(value)
    try:
        test_time_model_overrides(defaults)
    except ConfigError as exc:
        raise SystemExit(f"--set: {exc}") from None
    return defaults


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("checkpoint")
    parser.add_argument("name", help="shipped model name, e.g. synthetic-car")
    parser.add_argument(
        "--config", help="the shipped config of its test-time defaults, e.g. synthetic_car"
    )
    parser.add_argument(
        "--set", action="append", default=[], metavar="model.FIELD=VALUE",
        help=f"a test-time model default of the entry ({', '.join(TEST_TIME_MODEL_FIELDS)})",
    )  # fmt: skip
    args = parser.parse_args(argv)
    model_defaults = parse_model_defaults(args.set)
    ckpt = load_checkpoint(args.checkpoint)
    out = export_weights(ckpt, WEIGHTS / f"{args.name}.pt", half=True)
    registry_path = WEIGHTS / "models.json"
    registry = json.loads(registry_path.read_text()) if registry_path.is_file() else {}
    epoch, best = trained_epoch_and_best(ckpt)
    previous = registry.get(args.name, {})
    config = args.config or previous.get("config")
    model_defaults = model_defaults or previous.get("model")
    if config is not None and config not in shipped_configs():
        names = ", ".join(shipped_configs())
        raise SystemExit(f"--config {config}: not a shipped config ({names})")
    registry[args.name] = {
        "file": out.name,
        "category": ckpt["config"]["data"]["category"],
        "epoch": epoch,
        "best_val": best,
        "source": str(args.checkpoint),
        **({"config": config} if config else {}),
        **({"model": model_defaults} if model_defaults else {}),
    }
    registry_path.write_text(json.dumps(registry, indent=2, sort_keys=True) + "\n")
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB) and {registry_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
