"""The objects ``mcstn track`` follows: one ``--box``, or the rows of a ``--boxes`` CSV
(``track_id,class,x,y,z,w,l,h,yaw``, first frame), and the check that each first box holds
scan points (a box in the wrong frame, units or order holds none)."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcstn.errors import ConfigError, TrackerInputError
from mcstn.geometry import BOX_FIELDS, points_in_box

MIN_FIRST_POINTS = 5  # a first box holding fewer scan points is refused (--allow-empty-start)
BOXES_COLUMNS = ("track_id", "class", *BOX_FIELDS)
BOX_EXAMPLE = "--box 12.1,-3.4,-0.9,1.8,4.3,1.6,0.12"


@dataclass
class Target:
    """One object to track: its id and class (None for a ``--box`` run) and first box (7,)."""

    box: np.ndarray
    track_id: int | None = None
    category: str | None = None

    @property
    def label(self) -> str:
        name = "the first box" if self.track_id is None else f"track {self.track_id}"
        return name + (f" ({self.category})" if self.category else "")


def parse_box(text: str) -> np.ndarray:
    """``"x,y,z,w,l,h,yaw"`` (metres, radians) -> (7,)."""
    form = f"expected 7 comma-separated numbers x,y,z,w,l,h,yaw, e.g. {BOX_EXAMPLE}"
    words = text.split()
    if "," not in text and len(words) > 1:
        raise ConfigError(f"--box {text!r}: {form} (here: --box {','.join(words)})")
    try:
        values = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        raise ConfigError(f"--box {text!r}: {form}") from None
    if len(values) != 7:
        raise ConfigError(
            f"--box {text!r}: expected 7 numbers (x,y,z,w,l,h,yaw), got {len(values)}; "
            f"write them comma-separated, e.g. {BOX_EXAMPLE}"
        )
    return np.array(values)


def read_boxes_csv(path: str | Path) -> list[Target]:
    """The objects of a ``--boxes`` CSV (header ``track_id,class,x,y,z,w,l,h,yaw``)."""
    from mcstn.cli.track_setup import canonical_class

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"--boxes {path}: file not found")
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in BOXES_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise ConfigError(
                f"--boxes {path}: columns {','.join(BOXES_COLUMNS)} needed; missing "
                f"{','.join(missing)} (found {','.join(reader.fieldnames or []) or 'none'})"
            )
        targets, seen = [], set()
        for line_number, row in enumerate(reader, 2):
            try:
                box = np.array([float(row[k]) for k in BOX_FIELDS])
            except (TypeError, ValueError):
                raise ConfigError(f"--boxes {path}:{line_number}: x..yaw must be numbers") from None
            text = str(row["track_id"] or "").strip()
            try:
                track_id = int(text)
            except ValueError:
                raise ConfigError(
                    f"--boxes {path}:{line_number}: track_id {text!r} is not a whole number "
                    "(the outputs' track_id is an integer: number the objects 0, 1, 2, ...)"
                ) from None
            if track_id in seen:
                raise ConfigError(f"--boxes {path}:{line_number}: track_id {track_id} repeated")
            seen.add(track_id)
            targets.append(Target(box, track_id, canonical_class(row["class"] or "")))
    if not targets:
        raise ConfigError(f"--boxes {path}: no objects")
    return targets


def first_box_counts(points: np.ndarray, targets: list[Target]) -> list[int]:
    """The first scan's points strictly inside each target's first box."""
    xyz = np.asarray(points)[:, :3]
    return [
        int(points_in_box(xyz, np.asarray(t.box, float)).sum()) if len(xyz) else 0 for t in targets
    ]


def first_box_problems(points: np.ndarray, targets: list[Target], minimum: int) -> list[str]:
    """One line per target whose first box holds fewer than ``minimum`` points of the first
    scan, with the nearest point's distance and hints (w/l swapped, yaw in degrees)."""
    problems = []
    xyz = np.asarray(points)[:, :3]
    for target, count in zip(targets, first_box_counts(points, targets)):
        box = np.asarray(target.box, dtype=np.float64)
        if count >= minimum:
            continue
        line = f"{target.label} holds {count} scan point{'s' * (count != 1)}"
        if len(xyz):
            nearest = float(np.min(np.linalg.norm(xyz - box[:3], axis=1)))
            line += f" (the nearest is {nearest:.1f} m from its centre)"
        swapped = box[[0, 1, 2, 4, 3, 5, 6]]
        swapped_count = int(points_in_box(xyz, swapped).sum()) if len(xyz) else 0
        if swapped_count > max(count, minimum - 1):
            line += f"; with w and l swapped it would hold {swapped_count}"
        if abs(box[6]) > 2 * np.pi:
            line += f"; yaw {box[6]:g} looks like degrees (yaw is in radians)"
        problems.append(line)
    return problems


def check_first_boxes(points, targets: list[Target], minimum: int = MIN_FIRST_POINTS) -> None:
    """Refuse first boxes holding fewer than ``minimum`` points, saying what to check."""
    problems = first_box_problems(points, targets, minimum)
    if not problems:
        return
    raise TrackerInputError(
        "; ".join(problems) + f" (at least {minimum} needed to start). Check that the box is "
        "in the scans' frame (the sensor frame: not the camera's, nor a map's), in metres, and "
        "in the order x,y,z,w,l,h,yaw with w the width and l the length (many datasets write "
        "l,w,h). --allow-empty-start tracks anyway"
    )
