"""The bird's-eye picture of a mining run, for a person to check: the accumulated points
(scan 0's sensor frame, coloured by height above the ground), the sensor's path, the mined
boxes (numbered by object) and, optionally, the boxes the tests rejected (grey, with the
reason). Matplotlib Agg, no pyplot state."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from mcstn.geometry.boxes import bev_corners
from mcstn.mining.accumulate import Accumulated
from mcstn.mining.mine import MiningResult

MAX_POINTS = 400_000  # points drawn (evenly thinned)


def _outline(ax, box: np.ndarray, color: str, width: float) -> None:
    corners = bev_corners(np.asarray(box, dtype=np.float64))
    loop = np.concatenate([corners, corners[:1]])
    ax.plot(loop[:, 0], loop[:, 1], color=color, linewidth=width)
    front = corners[[0, 3]].mean(0)  # the +heading end (the heading is known up to 180 deg)
    ax.plot([box[0], front[0]], [box[1], front[1]], color=color, linewidth=width * 0.6)


def mining_figure(
    acc: Accumulated,
    result: MiningResult,
    path: str | Path,
    title: str = "",
    show_rejected: bool = False,
    dpi: int = 150,
) -> Path:
    """Write the picture to ``path`` (PNG) and return it. x to the right, y up, metres."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    step = max(1, len(acc.xyz) // MAX_POINTS)
    pts, h = acc.xyz[::step], acc.height[::step]
    order = np.argsort(h, kind="stable")  # the tops drawn last: a bird's-eye view
    pts, h = pts[order], h[order]
    lo = np.minimum(pts[:, :2].min(0), acc.sensors[:, :2].min(0)) if len(pts) else (-10, -10)
    hi = np.maximum(pts[:, :2].max(0), acc.sensors[:, :2].max(0)) if len(pts) else (10, 10)
    span = np.maximum(np.asarray(hi) - np.asarray(lo), 1.0)
    scale = 16.0 / max(span)
    fig = Figure(figsize=(max(4.0, span[0] * scale), max(3.0, span[1] * scale + 0.6)))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_facecolor("black")
    ax.scatter(
        pts[:, 0],
        pts[:, 1],
        c=h,
        s=0.4,
        cmap="turbo",
        vmin=0.0,
        vmax=2.5,
        marker=".",
        linewidths=0,
    )
    ax.plot(acc.sensors[:, 0], acc.sensors[:, 1], color="white", linewidth=1.0)
    if show_rejected:
        for fit in result.rejected_fits:
            _outline(ax, fit.box, "0.6", 0.6)
            ax.text(fit.box[0], fit.box[1], fit.reason or "", color="0.7", fontsize=4)
    for k, obj in enumerate(result.objects):
        color = "magenta" if obj.cls == "Van" else "lime"
        _outline(ax, obj.box, color, 1.0)
        ax.text(obj.box[0], obj.box[1] + obj.box[3], str(k), color=color, fontsize=5)
    ax.set_aspect("equal")
    ax.set_xlim(lo[0] - 2, hi[0] + 2)
    ax.set_ylim(lo[1] - 2, hi[1] + 2)
    ax.set_xlabel("x (m, scan 0)")
    ax.set_ylabel("y (m, scan 0)")
    cars = sum(o.cls == "Car" for o in result.objects)
    ax.set_title(
        f"{title}{' - ' if title else ''}{len(result.objects)} still vehicles "
        f"({cars} Car green, {len(result.objects) - cars} Van magenta); white: sensor path",
        fontsize=8,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    return path
