"""The tracking loop of ``mcstn track`` and its outputs: every object tracked frame by frame
through one pass over the scans (each scan read once), one tracker per object, and the JSON
/ CSV (:mod:`mcstn.data.track_files`) with paths that never overwrite one another.

Frame 0 is the given box (score 1). An object whose first box holds too few points is left
out (``status`` ``too_few_points``) when other objects are tracked; a skipped scan (unreadable,
``--skip-bad-scans``) gets a row flagged ``skipped`` for every object, and the trackers do not
see it."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from mcstn.cli.track_checks import scan_findings
from mcstn.cli.track_lost import lost_reason, registration_step
from mcstn.cli.track_targets import (
    MIN_FIRST_POINTS,
    Target,
    check_first_boxes,
    first_box_counts,
    first_box_problems,
)
from mcstn.data.track_files import (
    TOO_FEW_POINTS,
    TRACKED,
    TrackSeries,
    write_track_csv,
    write_track_json,
)
from mcstn.errors import ConfigError, ScanError
from mcstn.progress import Progress

LONG_INPUT = 50  # scans x objects from which a progress line is shown


def warn(message: str) -> None:
    print(f"mcstn track: warning: {message}", file=sys.stderr)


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


@dataclass
class TrackRun:
    """What one run tracked: a series per object (``--boxes`` order), the skipped scans
    (``{"frame", "file", "error"}``), the scans seen and the seconds the loop took after the
    first scan (networks loaded)."""

    series: list[TrackSeries]
    skipped: list[dict] = field(default_factory=list)
    frames: int = 0
    seconds: float = 0.0

    @property
    def tracked(self) -> list[TrackSeries]:
        return [s for s in self.series if s.status == TRACKED]

    @property
    def frames_per_second(self) -> float:
        """Scans per second after the first (every object stepped on each)."""
        return (self.frames - 1) / self.seconds if self.seconds > 0 else 0.0


def _row(frame, name, time, box, score, lost, search=None, reason="", skipped=False) -> dict:
    return {
        "frame": frame,
        "file": name,
        "time": time,
        "skipped": skipped,
        "box": None if box is None else [float(v) for v in box],
        "score": score,
        "search_points": search,
        "lost": lost,
        "lost_reason": reason,
    }


def _start(points, targets: list[Target], allow_empty_start: bool, minimum: int, single: bool):
    """The first-box point counts, and which targets start: every one, or (``--boxes``)
    those holding ``minimum`` points, the others named in a warning; refused when none holds
    enough (or the one ``--box``). Warnings for boxes whose height looks off."""
    counts = first_box_counts(points, targets)
    starts = [allow_empty_start or count >= minimum for count in counts]
    if not allow_empty_start and (single or not any(starts)):
        check_first_boxes(points, targets, minimum)  # raises, saying what to check
    if not all(starts):
        empty = [t for t, s in zip(targets, starts) if not s]
        for line in first_box_problems(points, empty, minimum):
            warn(f"{line}: left out (at least {minimum} needed; --allow-empty-start tracks it)")
    for target, started in zip(targets, starts):
        if started:
            for finding in scan_findings(points, target):
                warn(finding.message)
    return counts, starts


def _times(scans, skip_frames: bool, interval: float) -> list[float | None]:
    """The times the trackers get: the scans' own; where they have none and scans are
    skipped, nominal ones (frame x ``tracker.frame_interval_s``), so that the motion prior
    bridges the gap of a skipped scan."""
    if skip_frames and not any(t is not None for t in scans.timestamps):
        return [frame * interval for frame in range(len(scans))]
    return list(scans.timestamps)


def track_objects(
    scans,
    targets: list[Target],
    factory,
    allow_empty_start: bool = False,
    min_points: int = MIN_FIRST_POINTS,
    skip: dict[int, str] | None = None,
    skip_bad: bool = False,
    single: bool | None = None,
    progress: bool = True,
    poses=None,
) -> TrackRun:
    """Track ``targets`` through ``scans`` (a ScanSequence) with trackers of ``factory``
    (:class:`mcstn.cli.track_setup.TrackerFactory`). ``skip``: {frame: why} of scans found
    unreadable before tracking (skipped; an error without ``skip_bad``, which also skips
    those that fail to read during the run). ``poses``: the scans' sensor poses
    (:class:`mcstn.data.scene_poses.StreamPoses`; None: none), asked only where a tracker's
    stage reads them (design §3.11). The first boxes are checked before any network is
    loaded."""
    skip = dict(skip or {})
    if skip and not skip_bad:
        frame = min(skip)
        raise ScanError(f"{skip[frame]} (--skip-bad-scans tracks on without it)")
    single = len(targets) == 1 and targets[0].track_id is None if single is None else single
    run = TrackRun([TrackSeries([], t.track_id, t.category) for t in targets])
    errors = "skip" if skip_bad else "raise"
    trackers: dict[int, tuple] = {}  # target index -> (tracker, times)
    shown = progress and len(scans) * len(targets) >= LONG_INPUT
    bar = Progress(len(scans), "track", unit="frames", enabled=shown)
    began = time.perf_counter()
    try:
        for frame, points, problem in scans.frames(skip, errors):
            name, stamp = scans.names[frame], scans.timestamps[frame]
            run.frames += 1
            if frame == 0:
                if points is None:
                    raise ScanError(f"{problem}: the first boxes are given in this first scan")
                options = (allow_empty_start, min_points, single, bool(skip))
                posed = _begin(run, scans, points, targets, factory, trackers, *options, poses)
                began = time.perf_counter()
            elif points is None:
                run.skipped.append({"frame": frame, "file": name, "error": problem})
                for k in trackers:
                    run.series[k].rows.append(
                        _row(frame, name, stamp, None, None, None, skipped=True)
                    )
            else:
                pose = poses.pose(frame, points) if posed else None
                for k, (tracker, times) in trackers.items():
                    result = _step(factory, tracker, points, times[frame], pose)
                    reason = lost_reason(factory.method, result)
                    values = (result.box, result.score, result.lost, result.search_points)
                    run.series[k].rows.append(_row(frame, name, stamp, *values, reason))
            bar.update(1)
    except ScanError as exc:
        if skip_bad:
            raise
        raise ScanError(f"{exc} (--skip-bad-scans tracks on without it)") from None
    finally:
        run.seconds = time.perf_counter() - began
        if shown:
            bar.close()
    return run


NO_POSES = (
    "the hold of objects still in the world (tracker.hold) needs the scans' poses: give "
    "--poses FILE, or install kiss-icp (pip install kiss-icp) to estimate them; "
    "tracking without it"
)


def _begin(
    run, scans, points, targets, factory, trackers, allow_empty, minimum, single, gaps, poses
) -> bool:
    """Frame 0: which objects start, their trackers and first rows; whether the scans' poses
    are to be found (a started tracker reads them, and they can come)."""
    posed, warned = False, False
    can_pose = poses is not None and poses.available
    counts, starts = _start(points, targets, allow_empty, minimum, single)
    name, stamp = scans.names[0], scans.timestamps[0]
    for k, (target, count, started) in enumerate(zip(targets, counts, starts)):
        track = run.series[k]
        track.first_box_points = count
        if not started:
            track.status = TOO_FEW_POINTS
            continue
        tracker = factory.new(target.category)
        interval = factory.frame_interval(tracker)
        times = _times(scans, gaps, interval)
        when = {"timestamp": times[0]} if factory.method == "mcstn" else {}
        if factory.method == "mcstn" and tracker.pipeline.uses_poses:  # design §3.11
            if can_pose:
                posed, when["pose"] = True, poses.pose(0, points)
            elif not warned and (poses is None or poses.source != "none"):
                warned = True
                warn(NO_POSES)
        tracker.init(points, target.box, seed=factory.seed, **when)
        trackers[k] = (tracker, times)
        track.rows.append(_row(0, name, stamp, target.box, 1.0, False))
    return posed


def _step(factory, tracker, points, when: float | None, pose=None):
    """One tracking step; MCSTN gets the scan's time (its motion prior, design §3.4) and pose
    (design §3.11), the registration tracker scores its fit."""
    if factory.method == "mcstn":
        return tracker.track(points, timestamp=when, pose=pose)
    if factory.method == "registration":
        return registration_step(tracker, points)
    return tracker.track(points)


def write_configs(factory, run: TrackRun, json_path: Path, single: bool) -> list[Path]:
    """MCSTN's run config (test-time values included) next to the boxes: ``b.config.yaml``,
    or one ``b.CLASS.config.yaml`` per class of the tracked objects of ``--boxes``."""
    from mcstn.config import save_config

    if factory.method != "mcstn":
        return []
    if single:
        paths = {run.series[0].category: json_path.with_suffix(".config.yaml")}
    else:
        classes = dict.fromkeys(t.category for t in run.tracked)
        paths = {c: json_path.with_suffix(f".{c}.config.yaml") for c in classes}
    for category, path in paths.items():
        save_config(factory.network(category)[1], path)
    return list(paths.values())


def write_outputs(run: TrackRun, out, meta: dict, rerun=None) -> tuple[Path, Path]:
    """Write the JSON and the CSV of ``run``; returns their paths."""
    json_path, csv_path = output_paths(out, rerun)
    json_path.parent.mkdir(parents=True, exist_ok=True)
    write_track_json(json_path, run.series, {**meta, "skipped_scans": run.skipped})
    write_track_csv(csv_path, run.series)
    return json_path, csv_path
