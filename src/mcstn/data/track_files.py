"""The files ``mcstn track`` writes, read back (for ``mcstn viz track`` and as labels to
compare with). One layout for one object and for many (docs/own-data.md documents every
field)::

    {"box_fields": ["x", ..., "yaw"], "scans": "my_drive", "method": "mcstn",
     "skipped_scans": [{"frame", "file", "error"}, ...],
     "tracks": [{"track_id": 0, "class": "Car", "status": "tracked",
                 "first_box_points": 312, "frames": [row, ...]}, ...]}

A row is ``{"frame", "file", "time", "skipped", "box", "score", "search_points", "lost",
"lost_reason"}``. The CSV beside it holds the same fields, one line per track and frame
(``track_id,class,status,first_box_points,frame,file,time,skipped,x,...,yaw,score,
search_points,lost,lost_reason``); an object left out at the start has one line with its
track fields only. Files hold metres and radians to 3 decimals (millimetres,
milliradians), scores to 3 and times to 6 (microseconds).

Older files (``{"frames": [...]}`` of one object, string ``track_id``) read as well.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcstn.errors import DataError
from mcstn.geometry import BOX_FIELDS

TRACKED = "tracked"  # status of an object that was tracked
TOO_FEW_POINTS = "too_few_points"  # status of one left out: its first box held too few points
LOST_REASONS = ("no_points", "low_score", "registration_lost", "jump")
TRACK_FIELDS = ("track_id", "class", "status", "first_box_points")
_BEFORE_BOX = ("frame", "file", "time", "skipped")
_AFTER_BOX = ("score", "search_points", "lost", "lost_reason")
ROW_FIELDS = (*_BEFORE_BOX, "box", *_AFTER_BOX)  # a JSON row
CSV_FIELDS = (*TRACK_FIELDS, *_BEFORE_BOX, *BOX_FIELDS, *_AFTER_BOX)  # a CSV line
DECIMALS = {"box": 3, "score": 3, "time": 6}


@dataclass
class TrackSeries:
    """One object's rows (see the module doc). ``track_id`` is None for the single object of
    a ``--box`` run (written as 0) and ``category`` None when no class is known."""

    rows: list[dict]
    track_id: int | str | None = None
    category: str | None = None
    status: str = TRACKED
    first_box_points: int | None = None

    @property
    def frames(self) -> list[int]:
        return [int(r["frame"]) for r in self.rows]

    @property
    def boxes(self) -> np.ndarray:
        """(N, 7) boxes, one per row."""
        return np.array([r["box"] for r in self.rows], dtype=np.float64).reshape(-1, 7)

    @property
    def scores(self) -> np.ndarray:
        return np.array([float(r.get("score") or 0.0) for r in self.rows])

    @property
    def lost(self) -> np.ndarray:
        return np.array([bool(r.get("lost", False)) for r in self.rows])

    def row_at(self, frame: int) -> dict | None:
        """The row of ``frame`` (None when the series has none there)."""
        return next((r for r in self.rows if int(r["frame"]) == frame), None)

    def tracked_rows(self) -> TrackSeries:
        """The series without its skipped frames (rows with a box only)."""
        rows = [r for r in self.rows if r.get("box") is not None and not r.get("skipped")]
        return TrackSeries(rows, self.track_id, self.category, self.status, self.first_box_points)


def rounded_row(row: dict) -> dict:
    """``row`` with every field of :data:`ROW_FIELDS` (None where unknown) and the numbers
    rounded as files hold them (:data:`DECIMALS`)."""
    out = {name: row.get(name) for name in ROW_FIELDS}
    out["skipped"] = bool(row.get("skipped", False))
    out["lost_reason"] = row.get("lost_reason") or ""
    if out["box"] is not None:
        out["box"] = [round(float(v), DECIMALS["box"]) for v in out["box"]]
    for name in ("score", "time"):
        if out[name] is not None:
            out[name] = round(float(out[name]), DECIMALS[name])
    if out["search_points"] is not None:
        out["search_points"] = int(out["search_points"])
    if out["lost"] is not None:
        out["lost"] = bool(out["lost"])
    return out


def _track_id(track: TrackSeries) -> int | str:
    return 0 if track.track_id is None else track.track_id


def write_track_json(path: Path, tracks: list[TrackSeries], meta: dict | None = None) -> None:
    """The JSON of ``tracks`` (one or many objects, one layout); ``meta``: the top-level
    fields beside ``box_fields`` and ``tracks`` (``scans``, ``method``, ``skipped_scans``)."""
    payload = {"box_fields": list(BOX_FIELDS), **(meta or {})}
    payload["tracks"] = [
        {
            "track_id": _track_id(t),
            "class": t.category,
            "status": t.status,
            "first_box_points": t.first_box_points,
            "frames": [rounded_row(r) for r in t.rows],
        }
        for t in tracks
    ]
    path.write_text(json.dumps(payload, indent=2))


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def write_track_csv(path: Path, tracks: list[TrackSeries]) -> None:
    """The CSV of ``tracks``: the fields of the JSON (:data:`CSV_FIELDS`), one line per track
    and frame, one line of track fields for an object without frames."""
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(CSV_FIELDS)
        for track in tracks:
            head = [_track_id(track), track.category, track.status, track.first_box_points]
            if not track.rows:
                writer.writerow([_cell(v) for v in head] + [""] * (len(CSV_FIELDS) - len(head)))
            for row in map(rounded_row, track.rows):
                box = row["box"] if row["box"] is not None else [None] * len(BOX_FIELDS)
                values = [row["frame"], row["file"], row["time"], row["skipped"], *box]
                values += [row["score"], row["search_points"], row["lost"], row["lost_reason"]]
                writer.writerow([_cell(v) for v in [*head, *values]])


def read_tracks(path: str | Path) -> list[TrackSeries]:
    """The tracked series of a track JSON or CSV (this layout or an older one), without
    skipped frames and without objects left out at the start. Raises :class:`DataError`."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: track file not found")
    if path.suffix.lower() == ".csv":
        series = _read_csv(path)
    else:
        series = _read_json(path)
    series = [s.tracked_rows() for s in series]
    series = [s for s in series if s.rows]
    if not series:
        raise DataError(f"{path}: no tracked rows")
    return series


def _read_json(path: Path) -> list[TrackSeries]:
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise DataError(f"{path}: not a track JSON ({exc})") from None
    try:
        if isinstance(data, dict) and "tracks" in data:
            return [
                TrackSeries(
                    _checked(t["frames"]),
                    _id(t.get("track_id")),
                    t.get("class"),
                    t.get("status", TRACKED),
                    t.get("first_box_points"),
                )
                for t in data["tracks"]
            ]
        if isinstance(data, dict) and "frames" in data:
            return [TrackSeries(_checked(data["frames"]))]
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{path}: malformed track JSON ({type(exc).__name__}: {exc})") from None
    raise DataError(f"{path}: not a track JSON (no 'frames' or 'tracks'; written by mcstn track?)")


def _id(value):
    """A track id as written: an int where it reads as one."""
    if value is None:
        return None
    text = str(value).strip()
    return int(text) if text.lstrip("-").isdigit() else text


def _checked(rows: list) -> list[dict]:
    for row in rows:
        box = row.get("box")
        if box is not None and len(box) != 7:
            raise ValueError(f"frame {row['frame']}: a box of {len(box)} numbers")
        int(row["frame"])
    return list(rows)


def _flag(text) -> bool:
    return str(text or "").strip().lower() in ("true", "1")


def _read_csv(path: Path) -> list[TrackSeries]:
    with path.open(newline="") as f:
        lines = list(csv.DictReader(f))
    series: dict[tuple, TrackSeries] = {}
    try:
        for line in lines:
            key = (_id(line.get("track_id")), line.get("class") or None)
            if key not in series:
                points = line.get("first_box_points")
                status = line.get("status") or TRACKED
                series[key] = TrackSeries(
                    [], key[0], key[1], status, int(points) if points else None
                )
            if not str(line.get("frame", "")).strip():
                continue  # an object left out at the start: its track fields only
            skipped = _flag(line.get("skipped"))
            row = {
                "frame": int(line["frame"]),
                "file": line.get("file", ""),
                "skipped": skipped,
                "box": None if skipped else [float(line[k]) for k in BOX_FIELDS],
                "score": float(line.get("score") or 0.0),
                "lost": _flag(line.get("lost")),
                "lost_reason": line.get("lost_reason") or "",
            }
            if line.get("time"):
                row["time"] = float(line["time"])
            if line.get("search_points"):
                row["search_points"] = int(line["search_points"])
            series[key].rows.append(row)
    except (KeyError, TypeError, ValueError) as exc:
        fields = ",".join(["frame", *BOX_FIELDS])
        raise DataError(f"{path}: a track CSV needs the columns {fields} ({exc})") from None
    if not series:
        raise DataError(f"{path}: no rows")
    return list(series.values())
