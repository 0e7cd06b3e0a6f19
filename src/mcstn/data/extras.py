"""Optional readers' libraries (the ``[recordings]`` extra): imported on first use, with an
error that names the package to install when one is missing."""

from __future__ import annotations

import importlib
from types import ModuleType

from mcstn.errors import ScanError

EXTRA = "recordings"
# module -> the PyPI package that provides it
PACKAGES = {
    "rosbags": "rosbags",
    "mcap": "mcap",
    "mcap_ros2": "mcap-ros2-support",
    "plyfile": "plyfile",
    "laspy": "laspy",
}


def require(module: str, purpose: str) -> ModuleType:
    """Import ``module`` (e.g. ``"plyfile"``) for ``purpose`` (e.g. ``".ply scans"``); a
    :class:`ScanError` saying what to install when it is absent."""
    try:
        return importlib.import_module(module)
    except ImportError:
        package = PACKAGES.get(module.split(".")[0], module)
        raise ScanError(
            f"reading {purpose} needs the {package} package: pip install 'mcstn[{EXTRA}]' "
            f"(or pip install {package})"
        ) from None
