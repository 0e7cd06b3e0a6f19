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
from mcstn.viz.bev import (
    BOX_COLOURS,
    GREY_HEIGHTS,
    _draw_box_sets,
    _frame_axes,
    add_colour_bar,
    colour_limits,
    draw_raster,
    grey_map,
    raster_points,
    render_bev,
)

LABEL_COLOUR = "lime"  # dashed; no track colour is green, and the points are grey
MARGIN = 10.0  # metres shown around the tracks' boxes
FOLLOW_MIN_HALF_WIDTH = 6.0  # m: --follow shows at least +-6 m around the object ...
FOLLOW_LENGTHS = 5.0  # ... and at least 5 of its lengths


def track_extent(series: list[TrackSeries], margin: float = MARGIN) -> tuple[float, ...]:
    """(xmin, xmax, ymin, ymax): a square around every box of ``series`` plus ``margin``
    metres."""
    centres = np.concatenate([s.boxes[:, :2] for s in series if s.rows])
    lo, hi = centres.min(0) - margin, centres.max(0) + margin
    middle, half = (lo + hi) / 2, float((hi - lo).max()) / 2
    return middle[0] - half, middle[0] + half, middle[1] - half, middle[1] + half


def find_track(tracks: list[TrackSeries], track_id) -> TrackSeries:
    """The series of ``track_id`` (compared as text; a single track: None or its id)."""
    if track_id is None:
        return tracks[0]
    for track in tracks:
        if str(track.track_id) == str(track_id) or (len(tracks) == 1 and track.track_id is None):
            return track
    ids = ", ".join(str(t.track_id) for t in tracks)
    raise ConfigError(f"--follow {track_id}: no such track (the tracks: {ids})")


def view_extent(
    tracks: list[TrackSeries], frame: int, zoom: float | None = None, follow=None
) -> tuple[float, ...]:
    """The view of ``frame``: fitted to every track (:func:`track_extent`) by default;
    ``zoom`` (metres) = the half-width of a square around the fitted view's centre, or with
    ``follow`` (a track id; ``"track"`` or None for a single track) around that track's box
    at ``frame`` (its last box before, where the frame has none); following without ``zoom``
    shows 5 of the object's lengths (at least +-6 m)."""
    if follow is None:
        fitted = track_extent(tracks)
        if zoom is None:
            return fitted
        centre = ((fitted[0] + fitted[1]) / 2, (fitted[2] + fitted[3]) / 2)
        half = float(zoom)
    else:
        track = find_track(tracks, None if follow == "track" else follow)
        before = [i for i, f in enumerate(track.frames) if f <= frame] or [0]
        box = track.boxes[before[-1]]
        centre = (box[0], box[1])
        half = float(zoom) if zoom else max(FOLLOW_MIN_HALF_WIDTH, FOLLOW_LENGTHS * box[3:5].max())
    return centre[0] - half, centre[0] + half, centre[1] - half, centre[1] + half


def matching_labels(tracks: list[TrackSeries], labels: list[TrackSeries] | None) -> list:
    """For each track, its label series or None."""
    if not labels:
        return [None] * len(tracks)
    if len(tracks) == 1 and len(labels) == 1:
        return list(labels)
    by_id = {str(s.track_id): s for s in labels}
    return [by_id.get(str(t.track_id)) for t in tracks]


def track_colour(k: int) -> str:
    """The colour of the ``k``-th track: saturated, never the labels' green nor grey."""
    return BOX_COLOURS[k % len(BOX_COLOURS)]


def frame_artists(tracks, frame: int, labels=None) -> tuple[list[dict], list]:
    """(box sets of ``render_bev``, paths (centres (K, 2), colour)) of ``frame``: each
    track's box (its colour, id and score; "lost" when flagged) and path so far, the labels'
    boxes dashed."""
    sets, paths = [], []
    for k, (track, label) in enumerate(zip(tracks, matching_labels(tracks, labels))):
        colour = track_colour(k)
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
    return sets, paths


def _draw_paths(axes, paths) -> None:
    for centres, colour in paths:
        if len(centres) > 1:
            axes.plot(centres[:, 0], centres[:, 1], color=colour, linewidth=0.8, alpha=0.8)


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
    """The BEV Figure of ``frame``: the scan in grey by height with its colour bar, each
    track's box and path so far (:func:`frame_artists`), the labels' boxes dashed."""
    sets, paths = frame_artists(tracks, frame, labels)
    fig = render_bev(
        points,
        box_sets=sets,
        extent=extent or track_extent(tracks),
        title=title,
        figsize=figsize,
        dpi=dpi,
        point_size=2.0,
        raster=True,
        colorbar=True,
    )
    _draw_paths(fig.axes[0], paths)
    return fig


class FrameCanvas:
    """One BEV figure drawn again for every frame of a GIF: the layout, the colour bar (one
    scale for the whole GIF) and the raster's size are made once, each frame only swaps the
    points' image and the boxes. About 4x less CPU than a new figure of scattered points per
    frame (docs/visualisation.md)."""

    def __init__(self, extent, limits, figsize=(7.0, 7.0), dpi: int = 90, title: str = " "):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize
        from matplotlib.figure import Figure

        self.fig = Figure(figsize=figsize, dpi=dpi)
        FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_subplot(1, 1, 1)
        self.ax.set_facecolor("black")
        add_colour_bar(self.fig, self.ax, ScalarMappable(Normalize(*limits), grey_map()))
        _frame_axes(self.ax, extent, False, title)
        self.fig.tight_layout()
        self.image = draw_raster(self.ax, np.zeros((0, 4)), extent, limits, "height", GREY_HEIGHTS)
        self.shape = self.image.get_array().shape
        self.ax.plot([0], [0], marker=">", color="white", markersize=6)  # the sensor
        self._fixed = {id(a) for a in (*self.ax.lines, *self.ax.texts)}

    def render(self, points, sets, paths, extent, title) -> Image.Image:
        for artist in [*self.ax.lines, *self.ax.texts]:
            if id(artist) not in self._fixed:
                artist.remove()
        if self.ax.get_legend() is not None:
            self.ax.get_legend().remove()
        self.image.set_data(raster_points(points, extent, self.shape))
        self.image.set_extent((extent[0], extent[1], extent[2], extent[3]))
        handles = _draw_box_sets(self.ax, sets, False, True)
        _draw_paths(self.ax, paths)
        _frame_axes(self.ax, extent, False, title)
        if handles:
            self.ax.legend(handles=handles, loc="upper right", fontsize=8)
        return frame_image(self.fig)


def frame_image(fig) -> Image.Image:
    """A rendered Figure as an RGB image."""
    fig.canvas.draw()
    return Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())


def write_track_png(
    out, scans, tracks, labels=None, frame: int | None = None, zoom=None, follow=None
) -> Path:
    """The BEV PNG of ``frame`` (default: the last tracked frame); the view of
    :func:`view_extent`."""
    last = max(f for t in tracks for f in t.frames)
    frame = last if frame is None else int(frame)
    if not 0 <= frame < len(scans):
        raise ConfigError(f"--frame {frame}: the scans hold frames 0..{len(scans) - 1}")
    extent = view_extent(tracks, frame, zoom, follow)
    fig = frame_figure(scans[frame], tracks, frame, labels, extent, _title(scans, frame))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out


def write_track_gif(
    out, scans, tracks, labels=None, fps: float = 5.0, max_frames=None, zoom=None, follow=None
) -> Path:
    """A GIF of every frame (the first ``max_frames``) on one :class:`FrameCanvas`; one view
    for the whole run, or with ``follow`` one that moves with that track."""
    count = len(scans) if max_frames is None else min(len(scans), int(max_frames))
    images, canvas = [], None
    for frame, points in enumerate(scans):
        if frame >= count:
            break
        extent = view_extent(tracks, frame, zoom, follow)
        if canvas is None:
            inside = points[
                (points[:, 0] >= extent[0])
                & (points[:, 0] <= extent[1])
                & (points[:, 1] >= extent[2])
                & (points[:, 1] <= extent[3])
            ]
            canvas = FrameCanvas(extent, colour_limits(inside))
        sets, paths = frame_artists(tracks, frame, labels)
        image = canvas.render(points, sets, paths, extent, _title(scans, frame))
        # the fast octree palette: 4x faster than Pillow's default, as good on grey + boxes
        images.append(image.quantize(method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE))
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
