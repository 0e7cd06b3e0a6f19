"""Bird's-eye-view frames and an animated GIF of one tracked tracklet (matplotlib + Pillow)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from mcstn.geometry import search_half_extent
from mcstn.viz.bev import render_bev


def search_region_box(reference_box: np.ndarray) -> np.ndarray:
    """The search region around a reference box as a box (7,) (sensor frame, metres)."""
    half = search_half_extent(reference_box)  # (x = length, y = width, z) half-extents
    box = np.asarray(reference_box, dtype=np.float64).copy()
    box[4], box[3], box[5] = 2 * half[0], 2 * half[1], 2 * half[2]
    return box


def render_tracklet_frames(
    dataset,
    tracklet,
    pred_boxes: np.ndarray,
    max_frames: int | None = None,
    radius: float = 12.0,  # metres shown around the GT box
    figsize: tuple[float, float] = (5.0, 5.0),
    dpi: int = 80,
) -> list[Image.Image]:
    """One BEV image per frame: points (grey by height, its colour bar), GT box (green),
    prediction (red), search region."""
    frames = []
    count = len(tracklet.frames) if max_frames is None else min(max_frames, len(tracklet.frames))
    for i in range(count):
        gt = tracklet.boxes[i]
        points = dataset.load_points(tracklet, i)
        reference = pred_boxes[i - 1] if i > 0 else None
        fig = render_bev(
            points,
            box_sets=[
                {"boxes": gt[None], "color": "lime", "label": "ground truth"},
                {"boxes": pred_boxes[i][None], "color": "red", "label": "MCSTN"},
            ],
            search_region=None if reference is None else search_region_box(reference),
            extent=(gt[0] - radius, gt[0] + radius, gt[1] - radius, gt[1] + radius),
            title=f"{tracklet.category} {tracklet.id} frame {tracklet.frames[i]}",
            figsize=figsize,
            dpi=dpi,
            point_size=2.0,
            show_sensor=False,
            raster=True,  # grey points by height: the green and red boxes stay apart
            colorbar=True,
        )
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        frames.append(Image.fromarray(rgba[..., :3].copy()))
    return frames


def render_tracklet_gif(
    dataset,
    tracklet,
    pred_boxes: np.ndarray,
    out_path: str | Path,
    max_frames: int | None = None,
    png_dir: str | Path | None = None,
    fps: float = 10.0,
) -> Path:
    """Write the frames of :func:`render_tracklet_frames` as a GIF (and PNGs to ``png_dir``)."""
    images = render_tracklet_frames(dataset, tracklet, np.asarray(pred_boxes), max_frames)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    if png_dir is not None:
        png_dir = Path(png_dir)
        png_dir.mkdir(parents=True, exist_ok=True)
        for i, image in enumerate(images):
            image.save(png_dir / f"{i:06d}.png")
    images[0].save(
        out_path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0
    )
    return out_path
