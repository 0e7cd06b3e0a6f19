"""The experiment configs shipped inside the package (``mcstn/configs/*.yaml``; the repository's
top-level ``configs/`` is a link to that folder) and the lookup of ``--config NAME`` by stem."""

from __future__ import annotations

from pathlib import Path

from mcstn.errors import ConfigError

SHIPPED_CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"


def shipped_configs() -> dict[str, Path]:
    """Stem -> path of every shipped config, by name (e.g. ``kitti_car``)."""
    return {p.stem: p for p in sorted(SHIPPED_CONFIG_DIR.glob("*.yaml"))}


def resolve_config(source: str | Path) -> Path:
    """A config file: ``source`` itself when it is a file, else the shipped config whose stem
    (or file name) it is. Neither: :class:`ConfigError` listing the shipped names."""
    path = Path(source)
    if path.is_file():
        return path
    shipped = shipped_configs()
    if path.parent == Path(".") and path.suffix in ("", ".yaml"):
        found = shipped.get(path.stem if path.suffix == ".yaml" else path.name)
        if found is not None:
            return found
    raise ConfigError(
        f"config file not found: {source} (nor a shipped config of that name; shipped: "
        f"{', '.join(shipped) or 'none'})"
    )
