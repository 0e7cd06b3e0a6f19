"""The pictures of ``mcstn viz track``: grey points by height with a colour bar, track boxes in
colours apart from them, a view fitted to the tracks, ``--zoom`` / ``--follow``, and a GIF drawn
on one reused figure."""

from __future__ import annotations

import colorsys

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

from mcstn.cli.main import main
from mcstn.data.track_files import TrackSeries
from mcstn.viz import track_views
from mcstn.viz.bev import BOX_COLOURS, HEIGHT_LABEL, grey_map, raster_points


def _series(track_id, boxes):
    rows = [
        {"frame": i, "file": f"{i:06d}.bin", "box": list(map(float, b)), "score": 0.9}
        for i, b in enumerate(boxes)
    ]
    return TrackSeries(rows, track_id, "Car")


def test_raster_points_keeps_the_highest_point_per_cell():
    points = np.array([[0.5, 0.5, 1.0], [0.6, 0.4, 3.0], [3.5, 3.5, -1.0], [9.0, 9.0, 5.0]])
    image = raster_points(points, (0, 4, 0, 4), (4, 4), grow=0)
    assert image[3, 0] == 3.0  # row 3 = the lowest y; the higher of the two points
    assert image[0, 3] == -1.0  # row 0 = the highest y
    assert np.isnan(image).sum() == 14  # the point outside the extent is left out
    grown = raster_points(points, (0, 4, 0, 4), (4, 4), grow=1)
    assert grown[2, 0] == 3.0 and grown[3, 1] == 3.0 and np.isnan(grown[1, 1])


def test_track_colours_stay_apart_from_the_points_and_the_labels():
    greys = grey_map()(np.linspace(0, 1, 64))[:, :3]
    assert np.allclose(greys[:, 0], greys[:, 1]) and np.allclose(greys[:, 1], greys[:, 2])
    assert greys[0].min() > 0.15  # the lowest points are not the black background
    for k in range(len(BOX_COLOURS)):
        colour = track_views.track_colour(k)
        assert colorsys.rgb_to_hsv(*to_rgb(colour))[1] > 0.8  # saturated: never a grey
        assert to_rgb(colour) != to_rgb(track_views.LABEL_COLOUR)


def test_a_frame_has_a_height_colour_bar_and_its_boxes_in_track_colours(rng):
    ground = np.column_stack([rng.uniform(-20, 20, (20_000, 2)), np.full(20_000, -1.7)])
    tracks = [
        _series(0, [[5, 2, -0.9, 1.8, 4.4, 1.6, 0.0]]),
        _series(1, [[-6, -3, -1, 2, 3, 1.7, 0]]),
    ]
    fig = track_views.frame_figure(ground, tracks, 0)
    bar = fig.axes[1]
    assert bar.get_ylabel() == HEIGHT_LABEL
    image = np.asarray(track_views.frame_image(fig)).astype(int)
    for k in range(2):
        rgb = (np.array(to_rgb(track_views.track_colour(k))) * 255).astype(int)
        assert (np.abs(image - rgb).sum(-1) < 90).sum() > 20, f"track {k}'s box is drawn"
    # the points are grey: no pixel outside the boxes is coloured but the boxes' own colours
    spread = image.max(-1) - image.min(-1)
    assert (spread > 60).mean() < 0.02


def test_the_view_fits_the_tracks_zooms_and_follows():
    car = _series(0, [[10, 0, -1, 1.8, 4.4, 1.6, 0], [12, 1, -1, 1.8, 4.4, 1.6, 0]])
    walker = _series(7, [[-30, 5, -1, 0.6, 0.8, 1.7, 0], [-29, 5, -1, 0.6, 0.8, 1.7, 0]])
    fitted = track_views.view_extent([car, walker], 1)
    assert fitted[0] <= -30 - 10 and fitted[1] >= 12 + 10  # every box and the margin
    assert fitted[1] - fitted[0] == pytest.approx(fitted[3] - fitted[2])
    zoomed = track_views.view_extent([car, walker], 1, zoom=5)
    assert zoomed[1] - zoomed[0] == pytest.approx(10)
    followed = track_views.view_extent([car, walker], 1, follow="7")
    assert followed == pytest.approx((-35, -23, -1, 11))  # +-6 m around the pedestrian
    assert track_views.view_extent([car, walker], 0, zoom=20, follow=0) == (-10, 30, -20, 20)
    with pytest.raises(Exception, match="--follow 3: no such track"):
        track_views.view_extent([car, walker], 0, follow=3)


def test_the_gif_is_drawn_on_one_figure(tmp_path, scan_folder, tiny_checkpoint, monkeypatch):
    folder, box = scan_folder
    out = tmp_path / "run" / "boxes.json"
    argv = ["track", "--scans", str(folder), "--box", ",".join(map(str, box))]
    assert main([*argv, "--checkpoint", str(tiny_checkpoint), "--out", str(out)]) == 0
    made = []
    original = track_views.FrameCanvas.__init__

    def counted(self, *args, **kwargs):
        made.append(1)
        original(self, *args, **kwargs)

    monkeypatch.setattr(track_views.FrameCanvas, "__init__", counted)
    gif = tmp_path / "run.gif"
    argv = ["viz", "track", "--scans", str(folder), "--boxes", str(out), "--out", str(gif)]
    assert main([*argv, "--follow", "track", "--zoom", "8"]) == 0
    assert made == [1]
    frames = Image.open(gif)
    assert frames.n_frames == 4
    red = np.array([255, 0, 0])
    for k in range(frames.n_frames):
        frames.seek(k)
        rgb = np.asarray(frames.convert("RGB")).astype(int)
        assert (np.abs(rgb - red).sum(-1) < 60).sum() > 20, f"frame {k}: the track's box"
    assert main([*argv, "--zoom", "0"]) == 1
    assert main([*argv, "--follow", "9"]) == 1
