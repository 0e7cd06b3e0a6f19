"""The objects of a mined tree (``mcstn mine``, docs/mining.md) and their split by object.

A mined object seen in several runs of scans has one tracklet per run; its runs share its
points, so a held-out set that is not to leak into training is drawn by object, never by
tracklet or frame. ``mined.json`` maps each track id of ``label_02`` to its object.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mcstn.errors import DataError


def _summary(root: str | Path) -> dict[str, Any]:
    path = Path(root) / "mined.json"
    if not path.is_file():
        raise DataError(f"{root}: no mined.json; real pairs come from a tree `mcstn mine` wrote")
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise DataError(f"{path}: unreadable ({exc})") from None


def track_objects(root: str | Path) -> dict[int, int]:
    """Track id -> object index of the mined tree ``root`` (scene 0, as ``mcstn mine``
    writes it), from ``root/mined.json``."""
    summary = _summary(root)
    path = Path(root) / "mined.json"
    mapping = summary.get("track_objects")
    if mapping is None:
        raise DataError(
            f"{path} has no track_objects (written by an earlier release): run `mcstn mine` again"
        )
    return {int(track): int(obj) for track, obj in mapping.items()}


def observed_lengths(root: str | Path) -> dict[int, float]:
    """Object index -> the length (m) its points spanned before mining completed its box to
    the prior length (``observed_length_width`` of ``root/mined.json``)."""
    objects = _summary(root).get("objects", [])
    try:
        return {int(o["index"]): float(o["observed_length_width"][0]) for o in objects}
    except (KeyError, TypeError, IndexError, ValueError):
        raise DataError(f"{root}/mined.json: an object without observed_length_width") from None


def split_by_object(
    tracklets: Sequence[Any], objects: dict[int, int], val_share: float, seed: int = 0
) -> tuple[list[Any], list[Any]]:
    """(train, held-out) tracklets: ``val_share`` of the objects (rounded, at least one each
    side when ``val_share`` > 0), drawn by ``seed``, with every tracklet of an object on one
    side. Tracklets keep their order."""
    keys = []
    for t in tracklets:
        if int(t.track_id) not in objects:
            raise DataError(f"tracklet {t.id}: track id not in mined.json's track_objects")
        keys.append((str(t.scene), objects[int(t.track_id)]))
    unique = sorted(set(keys))
    if val_share <= 0:
        return list(tracklets), []
    if len(unique) < 2:
        raise DataError(
            f"{len(unique)} mined object(s): at least 2 are needed to hold one out for "
            "validation (mine a longer sequence, or set real_pairs.val_objects=0)"
        )
    n_val = min(max(1, round(val_share * len(unique))), len(unique) - 1)
    order = np.random.default_rng(seed).permutation(len(unique))
    held = {unique[i] for i in order[:n_val]}
    train = [t for t, k in zip(tracklets, keys) if k not in held]
    val = [t for t, k in zip(tracklets, keys) if k in held]
    return train, val
