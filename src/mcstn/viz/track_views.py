"""Pictures of ``mcstn track`` output over its scans: a bird's-eye-view PNG of one frame, a
GIF of every frame, or a Rerun recording. Tracks are
:class:`~mcstn.data.track_files.TrackSeries` (sensor frame, metres); labels to compare are
series of the same kind, matched to the tracks by ``track_id`` (a single track matches a
single label series), drawn dashed. Scans come from a
:class:`~mcstn.data.sequence.ScanSequence`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from mcstn.data.track_files import TrackSeries
from mcstn.errors import ConfigError
from mcstn.geometry import CropSettings
from mcstn.viz.bev import DEFAULT_COLORS, render_bev

LABEL_COLOUR = "lime"
MARGIN = 10.0  # metres shown around the tracks' boxes


def track_extent(series: list[TrackSeries], margin: float = MARGIN) -> tuple[float, ...]:
    """(xmin, xmax, ymin, ymax): a square around every box of ``series`` plus ``margin``
    metres."""
    centres = np.concatenate([s.boxes[:, :2] for s in series if s.rows])
    lo, hi = centres.min(0) - margin, centres.max(0) + margin
    middle, half = (lo + hi) / 2, float((hi - lo).max()) / 2
    return middle[0] - half, middle[0] + half, middle[1] - half, middle[1] + half


def matching_labels(tracks: list[TrackSeries], labels: list[TrackSeries] | None) -> list:
    """For each track, its label series or None."""
    if not labels:
        return [None] * len(tracks)
    if len(tracks) == 1 and len(labels) == 1:
        return list(labels)
    by_id = {str(s.track_id): s for s in labels}
    return [by_id.get(str(t.track_id)) for t in tracks]


def frame_figure(
    points: np.ndarray,
    tracks: list[TrackSeries],
    frame: int,
    labels: list[TrackSeries] | None = None,
    extent: tuple[float, ...] | None = None,
    title: str | None = None,
    figsize: tuple[float, float] = (7.0, 7.0),
    dpi: int = 90,
):
    """The BEV Figure of ``frame``: the scan, each track's box (its colour, id and score;
    "lost" when flagged) and path so far, and the labels' boxes dashed."""
    sets, paths = [], []
    for k, (track, label) in enumerate(zip(tracks, matching_labels(tracks, labels))):
        colour = DEFAULT_COLORS[(k + 1) % len(DEFAULT_COLORS)]  # green is the labels'
        row = track.row_at(frame)
        name = "track" if track.track_id is None else str(track.track_id)
        if row is not None:
            text = f"{name} {float(row.get('score', 0)):.2f}{' lost' if row.get('lost') else ''}"
            sets.append({"boxes": np.array(row["box"])[None], "color": colour, "texts": [text]})
        done = track.boxes[[i for i, f in enumerate(track.frames) if f <= frame]]
        paths.append((done[:, :2], colour))
        label_row = label.row_at(frame) if label is not None else None
        if label_row is not None:
            sets.append(
                {
                    "boxes": np.array(label_row["box"])[None],
                    "color": LABEL_COLOUR,
                    "linestyle": "--",
                    "label": "labels" if not any(s.get("label") for s in sets) else None,
                }
            )
    fig = render_bev(
        points,
        box_sets=sets,
        extent=extent or track_extent(tracks),
        title=title,
        figsize=figsize,
        dpi=dpi,
        point_size=2.0,
    )
    axes = fig.axes[0]
    for centres, colour in paths:
        if len(centres) > 1:
            axes.plot(centres[:, 0], centres[:, 1], color=colour, linewidth=0.8, alpha=0.8)
    return fig


def frame_image(fig) -> Image.Image:
    """A rendered Figure as an RGB image."""
    fig.canvas.draw()
    return Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())


def write_track_png(out, scans, tracks, labels=None, frame: int | None = None) -> Path:
    """The BEV PNG of ``frame`` (default: the last tracked frame)."""
    last = max(f for t in tracks for f in t.frames)
    frame = last if frame is None else int(frame)
    if not 0 <= frame < len(scans):
        raise ConfigError(f"--frame {frame}: the scans hold frames 0..{len(scans) - 1}")
    fig = frame_figure(scans[frame], tracks, frame, labels, title=_title(scans, frame))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out


def write_track_gif(out, scans, tracks, labels=None, fps: float = 5.0, max_frames=None) -> Path:
    """A GIF of every frame (the first ``max_frames``), one view for the whole run."""
    extent = track_extent(tracks)
    count = len(scans) if max_frames is None else min(len(scans), int(max_frames))
    images = []
    for frame, points in enumerate(scans):
        if frame >= count:
            break
        fig = frame_figure(points, tracks, frame, labels, extent, _title(scans, frame))
        images.append(frame_image(fig))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(out, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return out


def _title(scans, frame: int) -> str:
    time = scans.timestamps[frame] if frame < len(scans.timestamps) else None
    when = f", t = {time:.3f} s" if time is not None else ""
    return f"frame {frame} ({scans.names[frame]}{when})"


def write_track_recording(
    out,
    scans,
    tracks: list[TrackSeries],
    labels: list[TrackSeries] | None = None,
    method: str = "MCSTN",
    settings: CropSettings | None = None,
    max_scan_points: int | None = None,
) -> Path:
    """A Rerun recording: per track (entity ``track`` for a single one, else its id) the
    scans, search region, template, boxes and score (:func:`mcstn.viz.rerun.log_tracklet`),
    and the matching labels as ``ground_truth`` boxes at their frames."""
    from mcstn.viz.rerun import (
        DEFAULT_CROPS,
        GROUND_TRUTH,
        MAX_SCAN_POINTS,
        Recording,
        log_tracklet,
        method_colour,
    )

    recording = Recording(out, max_scan_points or MAX_SCAN_POINTS)
    try:
        for track, label in zip(tracks, matching_labels(tracks, labels)):
            name = "track" if track.track_id is None else str(track.track_id)
            series = {method: {"boxes": track.boxes, "score": track.scores}}
            frames = track.frames
            load = lambda i, frames=frames: scans[frames[i]]  # noqa: E731
            log_tracklet(
                recording, name, "scans", frames, load, series, None, settings or DEFAULT_CROPS
            )
            for row in label.rows if label is not None else []:
                recording.at(int(row["frame"]))
                colour = method_colour(GROUND_TRUTH, 0)
                entity = f"world/tracklets/{name}/{GROUND_TRUTH}"
                recording.boxes(entity, np.array(row["box"]), colour, GROUND_TRUTH)
    finally:
        recording.close()
    return Path(out)
