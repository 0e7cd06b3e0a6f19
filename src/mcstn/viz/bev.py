"""Bird's-eye-view plots of point clouds and boxes (matplotlib Agg, no pyplot state).

Coordinates are the sensor (velodyne) frame: x forward, y left, metres. By default x points
right and y up on the page; ``forward_up=True`` turns the view so that +x points up.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from mcstn.geometry.boxes import as_boxes, bev_corners

DEFAULT_COLORS = ("tab:green", "tab:red", "tab:blue", "tab:orange", "tab:purple", "tab:cyan")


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
) -> None:
    """Scatter the points (N, >=3, sensor frame) inside ``extent`` (metres; None: all)."""
    pts = np.asarray(points)
    if extent is not None:
        keep = (
            (pts[:, 0] >= extent[0])
            & (pts[:, 0] <= extent[1])
            & (pts[:, 1] >= extent[2])
            & (pts[:, 1] <= extent[3])
        )
        pts = pts[keep]
    px, py = _xy(pts[:, :2], forward_up)
    ax.scatter(px, py, s=point_size, linewidths=0, marker=".", **_point_colors(pts, color_by))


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
) -> Figure | Path:
    """BEV plot of ``points`` (N, >=3; coloured by height z, or reflectance with
    ``color_by="intensity"``, or one colour name) with boxes (K, 7).

    ``boxes`` + ``colors`` (one colour or one per box) + ``labels`` (text per box) draw one
    box set; ``box_sets`` draws several, each a dict ``{"boxes": (K, 7), "color": str,
    "label": legend text, "texts": per-box strings, "linestyle": "-", "linewidth": 1.5}``.
    Each box shows its heading as a line from the centre to the front edge.
    ``search_region`` is a box (7,) (e.g. an enlarged reference box) drawn dashed.
    ``extent`` = (xmin, xmax, ymin, ymax) metres in the sensor frame (None: fit the data).
    Returns the Figure, or writes a PNG to ``out_path`` and returns that path.
    """
    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_facecolor("black")
    if points is not None and len(points):
        _draw_points(ax, points, extent, color_by, point_size, forward_up)
    sets = list(box_sets or [])
    if boxes is not None and len(np.atleast_2d(boxes)):
        sets.insert(0, {"boxes": boxes, "color": colors, "texts": labels})
    handles = _draw_box_sets(ax, sets, forward_up, legend)
    if search_region is not None:
        handles.append(_draw_search_region(ax, search_region, forward_up))
    if show_sensor:
        ax.plot([0], [0], marker="^" if forward_up else ">", color="red", markersize=6)
    _frame_axes(ax, extent, forward_up, title)
    if handles and legend:
        ax.legend(handles=handles, loc="upper right", fontsize=8)
    fig.tight_layout()
    return _save_or_return(fig, out_path)
