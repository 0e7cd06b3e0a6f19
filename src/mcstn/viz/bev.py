"""Bird's-eye-view plots of point clouds and boxes (matplotlib Agg, no pyplot state).

Coordinates are the sensor (velodyne) frame: x forward, y left, metres. By default x points
right and y up on the page; ``forward_up=True`` turns the view so that +x points up.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from mcstn.geometry.boxes import as_boxes, bev_corners

DEFAULT_COLORS = ("tab:green", "tab:red", "tab:blue", "tab:orange", "tab:purple", "tab:cyan")
# Grey points (by height) under saturated boxes: a box of any of these colours stays apart from
# every point, which a rainbow map (turbo: blue rings, green walls) does not allow
GREY_HEIGHTS = "grey_heights"  # dark grey (lowest) to white (highest): grey_map()
BOX_COLOURS = ("red", "orange", "magenta", "cyan", "yellow", "deepskyblue")
HEIGHT_LABEL = "height z (m)"


def height_limits(z: np.ndarray) -> tuple[float, float]:
    """Colour limits of point heights: the 1st-99th percentiles, started a quarter of the span
    below the ground so that the ground stays visible on black."""
    if not len(z):
        return -2.0, 1.0
    lo, hi = float(np.percentile(z, 1)), float(np.percentile(z, 99.0))
    hi = max(hi, lo + 0.1)
    return lo - 0.25 * (hi - lo), hi


def raster_points(
    points: np.ndarray,
    extent: tuple[float, float, float, float],
    shape: tuple[int, int],
    value: str = "height",
    grow: int = 1,
) -> np.ndarray:
    """A (rows, cols) image of the points (N, >=3) inside ``extent`` (xmin, xmax, ymin, ymax;
    row 0 at ymax): per cell the highest point's z (``value="height"``) or the largest
    reflectance (``"intensity"``), NaN where no point falls; ``grow`` cells around each one
    (a dot of about a scatter marker's size). Draws 100k points in milliseconds, where a
    matplotlib scatter of them takes about half a second."""
    rows, cols = int(shape[0]), int(shape[1])
    pts = np.asarray(points)
    x0, x1, y0, y1 = (float(v) for v in extent)
    col = np.floor((pts[:, 0] - x0) / (x1 - x0) * cols).astype(np.int64)
    row = np.floor((y1 - pts[:, 1]) / (y1 - y0) * rows).astype(np.int64)
    inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
    values = pts[inside, 3] if value == "intensity" and pts.shape[1] > 3 else pts[inside, 2]
    image = np.full(rows * cols, -np.inf)
    np.maximum.at(image, row[inside] * cols + col[inside], values.astype(np.float64))
    image = image.reshape(rows, cols)
    for _ in range(max(int(grow), 0)):
        padded = np.pad(image, 1, constant_values=-np.inf)
        image = np.maximum.reduce(
            [padded[1:-1, 1:-1], padded[:-2, 1:-1], padded[2:, 1:-1]]
            + [padded[1:-1, :-2], padded[1:-1, 2:]]
        )
    image[np.isneginf(image)] = np.nan
    return image


def _xy(arr: np.ndarray, forward_up: bool) -> tuple[np.ndarray, np.ndarray]:
    """Page coordinates of sensor-frame (x, y)."""
    if forward_up:
        return -arr[..., 1], arr[..., 0]
    return arr[..., 0], arr[..., 1]


def _point_colors(pts: np.ndarray, color_by: str) -> dict:
    """``scatter`` colour arguments: height z (turbo), reflectance (magma) or one colour."""
    if color_by == "height":
        c = pts[:, 2]
        lo, hi = np.percentile(c, 1), np.percentile(c, 99.0)
        # start the scale below the ground so that it stays visible on black
        return dict(c=c, cmap="turbo", vmin=lo - 0.25 * (hi - lo), vmax=hi)
    if color_by == "intensity" and pts.shape[1] > 3:
        return dict(c=pts[:, 3], cmap="magma", vmin=0.0, vmax=max(0.6, float(pts[:, 3].max())))
    return dict(c=color_by if color_by not in ("height", "intensity") else "white")


def _draw_points(
    ax,
    points: np.ndarray,
    extent: tuple[float, float, float, float] | None,
    color_by: str,
    point_size: float,
    forward_up: bool,
    cmap: str | None = None,
):
    """Scatter the points (N, >=3, sensor frame) inside ``extent`` (metres; None: all).
    → the scatter (a colour bar's mappable)."""
    pts = _inside(np.asarray(points), extent)
    px, py = _xy(pts[:, :2], forward_up)
    colours = _point_colors(pts, color_by)
    if cmap is not None and "cmap" in colours:
        colours["cmap"] = grey_map(cmap)
    return ax.scatter(px, py, s=point_size, linewidths=0, marker=".", **colours)


def colour_limits(points: np.ndarray, color_by: str = "height") -> tuple[float, float]:
    """The colour limits of the points (N, >=3): :func:`height_limits` of z, or 0 to the
    largest reflectance (at least 0.6)."""
    pts = np.asarray(points)
    if color_by == "intensity" and pts.ndim == 2 and pts.shape[1] > 3:
        return 0.0, max(0.6, float(pts[:, 3].max()) if len(pts) else 1.0)
    return height_limits(pts[:, 2] if len(pts) else np.zeros(0))


def grey_map(cmap: str = GREY_HEIGHTS):
    """The points' colour map with empty cells (NaN) black; :data:`GREY_HEIGHTS` starts at a
    dark grey, so that the lowest points stay apart from the black background."""
    if cmap == GREY_HEIGHTS:
        from matplotlib.colors import LinearSegmentedColormap

        colour_map = LinearSegmentedColormap.from_list(GREY_HEIGHTS, [(0.22,) * 3, (1.0,) * 3])
    else:
        colour_map = matplotlib.colormaps[cmap].copy()
    return colour_map.with_extremes(bad="black")


def draw_raster(ax, points, extent, limits, color_by: str = "height", cmap: str = GREY_HEIGHTS):
    """The points as one image (:func:`raster_points`) at the axes' pixel size, NaN cells
    black, ``limits`` (vmin, vmax) in ``cmap``; x right, y up (not turned). → the image."""
    width, height = _axes_pixels(ax)
    image = raster_points(points, extent, (height, width), color_by)
    x0, x1, y0, y1 = extent
    return ax.imshow(
        image,
        extent=(x0, x1, y0, y1),
        origin="upper",
        cmap=grey_map(cmap),
        vmin=limits[0],
        vmax=limits[1],
        interpolation="nearest",
        zorder=0,
    )


def _axes_pixels(ax) -> tuple[int, int]:
    """(width, height) of the axes in pixels."""
    box = ax.get_window_extent()
    return max(int(round(box.width)), 16), max(int(round(box.height)), 16)


def add_colour_bar(fig: Figure, ax, mappable, label: str = HEIGHT_LABEL):
    """A slim colour bar of ``mappable`` beside ``ax``, labelled."""
    bar = fig.colorbar(mappable, ax=ax, fraction=0.04, pad=0.02)
    bar.set_label(label)
    return bar


def _inside(pts: np.ndarray, extent) -> np.ndarray:
    """The points inside ``extent`` (xmin, xmax, ymin, ymax; None: all)."""
    if extent is None or not len(pts):
        return pts
    keep = (
        (pts[:, 0] >= extent[0])
        & (pts[:, 0] <= extent[1])
        & (pts[:, 1] >= extent[2])
        & (pts[:, 1] <= extent[3])
    )
    return pts[keep]


def _draw_box_set(ax, spec: dict, index: int, forward_up: bool):
    """Outline, heading line and texts of one box set (``render_bev``'s ``box_sets`` entry);
    ``index`` picks its default colour. → the last line drawn (None for no boxes)."""
    bx = as_boxes(np.atleast_2d(spec["boxes"]))
    if not len(bx):
        return None
    col = spec.get("color") or DEFAULT_COLORS[index % len(DEFAULT_COLORS)]
    cols = [col] * len(bx) if isinstance(col, str) else list(col)
    texts = spec.get("texts")
    ls, lw = spec.get("linestyle", "-"), spec.get("linewidth", 1.4)
    corners = bev_corners(bx)  # (K, 4, 2)
    for i in range(len(bx)):
        cx, cy = _xy(np.concatenate([corners[i], corners[i][:1]]), forward_up)
        (line,) = ax.plot(cx, cy, color=cols[i], linestyle=ls, linewidth=lw)
        front = 0.5 * (corners[i][0] + corners[i][3])
        hx, hy = _xy(np.stack([bx[i, :2], front]), forward_up)
        ax.plot(hx, hy, color=cols[i], linewidth=lw)
        if texts is not None and i < len(texts) and texts[i]:
            tx, ty = _xy(corners[i].max(0) if not forward_up else corners[i][0], forward_up)
            ax.text(tx, ty, str(texts[i]), color=cols[i], fontsize=7)
    return line


def _draw_box_sets(ax, sets: Sequence[dict], forward_up: bool, legend: bool) -> list:
    """Every box set in order. → the legend handles (one line per labelled set)."""
    handles = []
    for k, spec in enumerate(sets):
        line = _draw_box_set(ax, spec, k, forward_up)
        if line is None:
            continue
        if spec.get("label") and legend:
            line.set_label(spec["label"])
            handles.append(line)
    return handles


def _draw_search_region(ax, search_region: np.ndarray, forward_up: bool):
    """The search region box (7,) dashed white. → its line (a legend handle)."""
    corners = bev_corners(as_boxes(search_region))
    cx, cy = _xy(np.concatenate([corners, corners[:1]]), forward_up)
    (line,) = ax.plot(cx, cy, color="white", linestyle="--", linewidth=1.0, label="search region")
    return line


def _frame_axes(
    ax, extent: tuple[float, float, float, float] | None, forward_up: bool, title: str | None
) -> None:
    """Limits (``extent`` turned with the view), equal aspect, axis labels and title."""
    if extent is not None:
        if forward_up:
            ax.set_xlim(-extent[3], -extent[2])
            ax.set_ylim(extent[0], extent[1])
        else:
            ax.set_xlim(extent[0], extent[1])
            ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("-y (m)" if forward_up else "x (m)")
    ax.set_ylabel("x (m)" if forward_up else "y (m)")
    if title:
        ax.set_title(title)


def _save_or_return(fig: Figure, out_path: str | Path | None) -> Figure | Path:
    """Write a PNG to ``out_path`` (→ the path), or return the Figure."""
    if out_path is not None:
        out_path = Path(out_path)
        out_path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out_path)
        return out_path
    return fig


def render_bev(
    points: np.ndarray | None,
    boxes: np.ndarray | None = None,
    *,
    box_sets: Sequence[dict] | None = None,
    colors: str | Sequence[str] | None = None,
    labels: Sequence[str] | None = None,
    search_region: np.ndarray | None = None,
    extent: tuple[float, float, float, float] | None = (-40.0, 60.0, -40.0, 40.0),
    color_by: str = "height",
    point_size: float = 1.0,
    title: str | None = None,
    forward_up: bool = False,
    figsize: tuple[float, float] = (10.0, 8.0),
    dpi: int = 120,
    out_path: str | Path | None = None,
    legend: bool = True,
    show_sensor: bool = True,
    cmap: str | None = None,
    raster: bool = False,
    colorbar: bool = False,
) -> Figure | Path:
    """BEV plot of ``points`` (N, >=3; coloured by height z, or reflectance with
    ``color_by="intensity"``, or one colour name) with boxes (K, 7).

    ``boxes`` + ``colors`` (one colour or one per box) + ``labels`` (text per box) draw one
    box set; ``box_sets`` draws several, each a dict ``{"boxes": (K, 7), "color": str,
    "label": legend text, "texts": per-box strings, "linestyle": "-", "linewidth": 1.5}``.
    Each box shows its heading as a line from the centre to the front edge.
    ``search_region`` is a box (7,) (e.g. an enlarged reference box) drawn dashed.
    ``extent`` = (xmin, xmax, ymin, ymax) metres in the sensor frame (None: fit the data).
    ``cmap`` replaces the points' colour map (height: turbo; :data:`GREY_HEIGHTS` keeps them
    apart from coloured boxes). ``raster`` draws the points as one image at the axes' pixel
    size (:func:`draw_raster`: far faster for big scans; needs ``extent``, not with
    ``forward_up``); ``colorbar`` adds the points' colour bar (height or reflectance).
    Returns the Figure, or writes a PNG to ``out_path`` and returns that path.
    """
    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_facecolor("black")
    pts = np.zeros((0, 4)) if points is None else np.asarray(points)
    if raster and extent is not None and not forward_up and color_by in ("height", "intensity"):
        limits = colour_limits(_inside(pts, extent), color_by)
        if colorbar:  # the bar first: the image is sized to the axes it leaves
            bar = ScalarMappable(Normalize(*limits), grey_map(cmap or GREY_HEIGHTS))
            add_colour_bar(fig, ax, bar, _bar_label(color_by))
        _frame_axes(ax, extent, forward_up, title)  # labels and title take their room first
        fig.tight_layout()
        draw_raster(ax, pts, extent, limits, color_by, cmap or GREY_HEIGHTS)
    else:
        if len(pts):
            drawn = _draw_points(ax, pts, extent, color_by, point_size, forward_up, cmap)
            if colorbar and color_by in ("height", "intensity"):
                add_colour_bar(fig, ax, drawn, _bar_label(color_by))
        raster = False
    sets = list(box_sets or [])
    if boxes is not None and len(np.atleast_2d(boxes)):
        sets.insert(0, {"boxes": boxes, "color": colors, "texts": labels})
    handles = _draw_box_sets(ax, sets, forward_up, legend)
    if search_region is not None:
        handles.append(_draw_search_region(ax, search_region, forward_up))
    if show_sensor:
        sensor = "white" if raster else "red"  # grey points: red is a track's colour
        ax.plot([0], [0], marker="^" if forward_up else ">", color=sensor, markersize=6)
    _frame_axes(ax, extent, forward_up, title)
    if handles and legend:
        ax.legend(handles=handles, loc="upper right", fontsize=8)
    if not raster:
        fig.tight_layout()
    return _save_or_return(fig, out_path)


def _bar_label(color_by: str) -> str:
    return "reflectance" if color_by == "intensity" else HEIGHT_LABEL
