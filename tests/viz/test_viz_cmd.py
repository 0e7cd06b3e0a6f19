"""``mcstn viz track`` (pictures of mcstn track output) and ``mcstn viz tracklet`` on an
evaluation folder (its own config and split)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mcstn.cli.main import main
from mcstn.data.track_files import read_tracks

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def tracked(tmp_path, scan_folder, tiny_checkpoint):
    """``mcstn track`` of the scan folder: (folder, boxes.json)."""
    folder, box = scan_folder
    out = tmp_path / "run" / "boxes.json"
    argv = ["track", "--scans", str(folder), "--box", ",".join(map(str, box))]
    assert main([*argv, "--checkpoint", str(tiny_checkpoint), "--out", str(out)]) == 0
    return folder, out


def test_viz_track_png_and_gif(tmp_path, tracked, capsys):
    folder, boxes = tracked
    argv = ["viz", "track", "--scans", str(folder), "--boxes", str(boxes)]
    assert main([*argv, "--out", str(tmp_path / "last.png")]) == 0
    image = Image.open(tmp_path / "last.png")
    assert image.size[0] > 300 and np.asarray(image).std() > 5  # something is drawn
    assert main([*argv, "--out", str(tmp_path / "all.gif"), "--frame", "1"]) == 0
    gif = Image.open(tmp_path / "all.gif")
    assert gif.n_frames == 4
    # the CSV reads as well, and labels (here: the same boxes) are drawn dashed beside them
    argv = ["viz", "track", "--scans", str(folder), "--boxes", str(boxes.with_suffix(".csv"))]
    assert main([*argv, "--labels", str(boxes), "--out", str(tmp_path / "cmp.png")]) == 0
    assert "wrote" in capsys.readouterr().out


def test_viz_track_draws_many_objects(tmp_path, scan_folder, tiny_checkpoint):
    folder, box = scan_folder
    other = box.copy()
    other[1] += 0.3
    rows = ["track_id,class,x,y,z,w,l,h,yaw"]
    rows += [f"{i},Car,{','.join(map(str, b))}" for i, b in ((0, box), (1, other))]
    (tmp_path / "first.csv").write_text("\n".join(rows) + "\n")
    out = tmp_path / "many.json"
    argv = ["track", "--scans", str(folder), "--boxes", str(tmp_path / "first.csv")]
    assert main([*argv, "--checkpoint", str(tiny_checkpoint), "--out", str(out)]) == 0
    argv = ["viz", "track", "--scans", str(folder), "--boxes", str(out)]
    assert main([*argv, "--out", str(tmp_path / "many.png")]) == 0


def test_viz_track_recording(tmp_path, tracked):
    pytest.importorskip("rerun")
    from tests.viz.test_rerun import read_recording

    folder, boxes = tracked
    out = tmp_path / "run.rrd"
    argv = ["viz", "track", "--scans", str(folder), "--boxes", str(boxes), "--out", str(out)]
    assert main([*argv, "--labels", str(boxes)]) == 0
    rec = read_recording(out)
    (series,) = read_tracks(boxes)  # one object: entity "track", or its id where it has one
    name = "track" if series.track_id is None else str(series.track_id)
    assert rec[f"/world/tracklets/{name}/MCSTN"]["frames"] == [0, 1, 2, 3]
    assert rec[f"/world/tracklets/{name}/ground_truth"]["frames"] == [0, 1, 2, 3]
    centres = rec[f"/world/tracklets/{name}/MCSTN"]["Boxes3D:centers"]
    frames = series.rows
    np.testing.assert_allclose(centres[3][0], frames[3]["box"][:3], atol=1e-5)


def test_viz_track_errors(tmp_path, tracked, capsys):
    folder, boxes = tracked
    argv = ["viz", "track", "--scans", str(folder), "--boxes", str(boxes)]
    assert main([*argv, "--out", str(tmp_path / "x.jpg")]) == 1
    assert "name a .png, .gif or .rrd file" in capsys.readouterr().err
    (tmp_path / "few").mkdir()
    (tmp_path / "few" / "000000.bin").write_bytes((folder / "000000.bin").read_bytes())
    argv = ["viz", "track", "--scans", str(tmp_path / "few"), "--boxes", str(boxes)]
    assert main([*argv, "--out", str(tmp_path / "x.png")]) == 1
    assert "reaches frame 3" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text('{"other": 1}')
    argv = ["viz", "track", "--scans", str(folder), "--boxes", str(tmp_path / "bad.json")]
    assert main([*argv, "--out", str(tmp_path / "x.png")]) == 1
    assert "not a track JSON" in capsys.readouterr().err


def test_viz_tracklet_takes_the_folders_config_and_split(tmp_path, tiny_checkpoint):
    argv = ["synth", "--out", str(tmp_path / "world"), "--scenes", "1", "--frames", "4"]
    assert main([*argv, "--beams", "16", "--azimuth-columns", "256", "--quiet"]) == 0
    argv = ["eval", "--config", str(REPO / "configs" / "synthetic_car.yaml")]
    argv += ["--set", f"data.root={tmp_path / 'world'}", "--checkpoint", str(tiny_checkpoint)]
    argv += ["--split", "all", "--max-tracklets", "1", "--quiet", "--out", str(tmp_path / "ev")]
    assert main(argv) == 0
    # no --config, no --split: the folder's config.yaml and its split ("all", not test)
    argv = ["viz", "tracklet", "--eval-dir", str(tmp_path / "ev"), "--out", str(tmp_path / "v")]
    assert main(argv) == 0
    assert len(list((tmp_path / "v").glob("*.gif"))) == 1
