"""The files ``mcstn track`` writes, read back (for ``mcstn viz track`` and as labels to
compare with): one object's JSON ``{"box_fields", "frames": [row, ...]}`` or many objects'
``{"box_fields", "tracks": [{"track_id", "class", "frames": [row, ...]}]}``, and the CSV
beside it (one line per frame; with ``track_id`` and ``class`` columns for many objects).

A row is ``{"frame", "file", ["time",] "box", "score", ["search_points",] "lost"}``: frame
index, the scan's name, its time in seconds (recordings), the box (x, y, z, w, l, h, yaw;
sensor frame, metres, radians), the tracker's score, the search region's point count
(frames after the first) and whether the frame was flagged lost.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcstn.errors import DataError
from mcstn.geometry import BOX_FIELDS


@dataclass
class TrackSeries:
    """One object's rows (see the module doc). ``track_id`` / ``category`` are None for the
    single object of a ``--box`` run."""

    rows: list[dict]
    track_id: str | None = None
    category: str | None = None

    @property
    def frames(self) -> list[int]:
        return [int(r["frame"]) for r in self.rows]

    @property
    def boxes(self) -> np.ndarray:
        """(N, 7) boxes, one per row."""
        return np.array([r["box"] for r in self.rows], dtype=np.float64).reshape(-1, 7)

    @property
    def scores(self) -> np.ndarray:
        return np.array([float(r.get("score", 0.0)) for r in self.rows])

    @property
    def lost(self) -> np.ndarray:
        return np.array([bool(r.get("lost", False)) for r in self.rows])

    def row_at(self, frame: int) -> dict | None:
        """The row of ``frame`` (None when the series has none there)."""
        return next((r for r in self.rows if int(r["frame"]) == frame), None)


def write_track_json(path: Path, tracks: list[TrackSeries], single: bool) -> None:
    """The JSON of one object (``single``: the first series) or of many."""
    if single:
        payload = {"box_fields": list(BOX_FIELDS), "frames": tracks[0].rows}
    else:
        payload = {
            "box_fields": list(BOX_FIELDS),
            "tracks": [
                {"track_id": t.track_id, "class": t.category, "frames": t.rows} for t in tracks
            ],
        }
    path.write_text(json.dumps(payload, indent=2))


def write_track_csv(path: Path, tracks: list[TrackSeries], single: bool) -> None:
    """The CSV: ``frame,file,[time,]x,y,z,w,l,h,yaw,score,lost``, with ``track_id,class``
    first for many objects (``time`` when the rows have it)."""
    timed = any("time" in r for t in tracks for r in t.rows)
    head = ["frame", "file", *(["time"] if timed else []), *BOX_FIELDS, "score", "lost"]
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(head if single else ["track_id", "class", *head])
        for track in tracks:
            ids = [] if single else [track.track_id, track.category]
            for row in track.rows:
                time = [row.get("time")] if timed else []
                values = [row["frame"], row["file"], *time, *row["box"], row["score"], row["lost"]]
                writer.writerow([*ids, *values])


def read_tracks(path: str | Path) -> list[TrackSeries]:
    """The series of a track JSON or CSV (either layout). Raises :class:`DataError`."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: track file not found")
    if path.suffix.lower() == ".csv":
        return _read_csv(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise DataError(f"{path}: not a track JSON ({exc})") from None
    try:
        if isinstance(data, dict) and "tracks" in data:
            return [
                TrackSeries(_checked(t["frames"]), str(t["track_id"]), t.get("class"))
                for t in data["tracks"]
            ]
        if isinstance(data, dict) and "frames" in data:
            return [TrackSeries(_checked(data["frames"]))]
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{path}: malformed track JSON ({type(exc).__name__}: {exc})") from None
    raise DataError(f"{path}: not a track JSON (no 'frames' or 'tracks'; written by mcstn track?)")


def _checked(rows: list) -> list[dict]:
    for row in rows:
        if len(row["box"]) != 7:
            raise ValueError(f"frame {row['frame']}: a box of {len(row['box'])} numbers")
        int(row["frame"])
    return list(rows)


def _read_csv(path: Path) -> list[TrackSeries]:
    with path.open(newline="") as f:
        lines = list(csv.DictReader(f))
    series: dict[tuple, TrackSeries] = {}
    try:
        for line in lines:
            key = (line.get("track_id"), line.get("class"))
            row = {
                "frame": int(line["frame"]),
                "file": line.get("file", ""),
                "box": [float(line[k]) for k in BOX_FIELDS],
                "score": float(line.get("score") or 0.0),
                "lost": str(line.get("lost", "")).strip().lower() in ("true", "1"),
            }
            if line.get("time"):
                row["time"] = float(line["time"])
            if key not in series:
                series[key] = TrackSeries([], key[0], key[1])
            series[key].rows.append(row)
    except (KeyError, TypeError, ValueError) as exc:
        fields = ",".join(["frame", *BOX_FIELDS])
        raise DataError(f"{path}: a track CSV needs the columns {fields} ({exc})") from None
    if not series:
        raise DataError(f"{path}: no rows")
    return list(series.values())
