"""The tracking loop of ``mcstn track`` and its outputs: every object tracked frame by frame
through one pass over the scans (each scan read once), one tracker per object, and the JSON
/ CSV (:mod:`mcstn.data.track_files`) with paths that never overwrite one another."""

from __future__ import annotations

from pathlib import Path

from mcstn.cli.track_targets import MIN_FIRST_POINTS, Target, check_first_boxes
from mcstn.data.track_files import TrackSeries, write_track_csv, write_track_json
from mcstn.errors import ConfigError


def output_paths(out: str | Path, rerun: str | Path | None = None) -> tuple[Path, Path]:
    """(JSON, CSV) of ``--out``: ``b.json`` -> b.json and b.csv; ``b.csv`` -> b.json and
    b.csv; another name ``b`` -> b and b.csv. ``--rerun`` may be neither."""
    out = Path(out)
    if out.suffix.lower() == ".csv":
        json_path, csv_path = out.with_suffix(".json"), out
    else:
        json_path, csv_path = out, out.with_suffix(".csv")
    if rerun is not None and Path(rerun).resolve() in (json_path.resolve(), csv_path.resolve()):
        raise ConfigError(f"--rerun {rerun} would overwrite the track output; name another file")
    return json_path, csv_path


def _row(frame: int, name: str, time: float | None, box, score, lost, search=None) -> dict:
    row = {"frame": frame, "file": name}
    if time is not None:
        row["time"] = time
    row.update({"box": [float(v) for v in box], "score": score})
    if search is not None:
        row["search_points"] = search
    row["lost"] = lost
    return row


def track_objects(
    scans,
    targets: list[Target],
    factory,
    allow_empty_start: bool = False,
    min_points: int = MIN_FIRST_POINTS,
) -> list[TrackSeries]:
    """Track ``targets`` through ``scans`` (a ScanSequence) with trackers of ``factory``
    (:class:`mcstn.cli.track_setup.TrackerFactory`). Frame 0 is the given box, score 1.
    The first boxes are checked before any network is loaded."""
    series = [TrackSeries([], t.track_id, t.category) for t in targets]
    trackers = []
    for frame, points in enumerate(scans):
        name, time = scans.names[frame], scans.timestamps[frame]
        if frame == 0:
            if not allow_empty_start:
                check_first_boxes(points, targets, min_points)
            trackers = [factory.new(t.category) for t in targets]
            for tracker, target, track in zip(trackers, targets, series):
                tracker.init(points, target.box, seed=factory.seed, **_when(factory, time))
                track.rows.append(_row(0, name, time, target.box, 1.0, False))
            continue
        for tracker, track in zip(trackers, series):
            result = tracker.track(points, **_when(factory, time))
            track.rows.append(
                _row(frame, name, time, result.box, result.score, result.lost, result.search_points)
            )
    return series


def _when(factory, time: float | None) -> dict:
    """The scan's timestamp for MCSTN's motion prior (design §3.4; baselines take none)."""
    return {"timestamp": time} if factory.method == "mcstn" and time is not None else {}


def write_configs(factory, targets: list[Target], json_path: Path, single: bool) -> list[Path]:
    """MCSTN's run config (test-time values included) next to the boxes: ``b.config.yaml``,
    or one ``b.CLASS.config.yaml`` per class of ``--boxes``."""
    from mcstn.config import save_config

    if factory.method != "mcstn":
        return []
    if single:
        paths = {None: json_path.with_suffix(".config.yaml")}
    else:
        classes = dict.fromkeys(t.category for t in targets)
        paths = {c: json_path.with_suffix(f".{c}.config.yaml") for c in classes}
    for category, path in paths.items():
        save_config(factory.network(category)[1], path)
    return list(paths.values())


def write_outputs(series: list[TrackSeries], out, single: bool, rerun=None) -> tuple[Path, Path]:
    """Write the JSON and the CSV of ``series``; returns their paths."""
    json_path, csv_path = output_paths(out, rerun)
    json_path.parent.mkdir(parents=True, exist_ok=True)
    write_track_json(json_path, series, single)
    write_track_csv(csv_path, series, single)
    return json_path, csv_path
