"""One call from a scan folder to a mined KITTI tracking tree: read the scans and the poses
(or estimate them with KISS-ICP), accumulate, mine, write the tree and the picture."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from mcstn.data.poses import estimate_poses, path_length, read_poses
from mcstn.data.scans import list_scans, read_scan
from mcstn.errors import DataError
from mcstn.mining.accumulate import Accumulated, accumulate
from mcstn.mining.figure import mining_figure
from mcstn.mining.mine import MiningResult, MiningSettings, mine
from mcstn.mining.tree import write_tree

# stage name, index, total -> None
Report = Callable[[str, int, int], None]


def mine_folder(
    scans_dir: str | Path,
    out: str | Path,
    poses_path: str | Path | None = None,
    settings: MiningSettings | None = None,
    scan_files: str = "bin",
    figure: str | Path | None = None,
    progress: Report | None = None,
) -> tuple[dict, Accumulated, MiningResult]:
    """Mine the still cars and vans of the scans in ``scans_dir`` (sorted by name; any
    format :func:`~mcstn.data.scans.read_scan` reads) into the tree ``out``. ``poses_path``: a
    KITTI odometry poses file (scan i's sensor frame into scan 0's); None estimates them with
    KISS-ICP (the ``odometry`` extra). ``figure``: the bird's-eye PNG (default
    ``out/mining.png``). Returns (summary, accumulated points, result); raises
    :class:`~mcstn.mining.mine.MiningError` for a refused sequence."""
    settings = settings or MiningSettings()
    paths = list_scans(scans_dir)
    if len(paths) < 2:
        raise DataError(f"{scans_dir}: {len(paths)} scans; mining needs a sequence of scans")
    total = len(paths)
    tick = (lambda stage: lambda i: progress(stage, i + 1, total)) if progress else None
    if poses_path is None:
        poses = estimate_poses(
            (read_scan(p) for p in paths), progress=tick("poses") if tick else None
        )
        source = "estimated by KISS-ICP"
    else:
        poses = read_poses(poses_path, n_scans=total)
        source = str(poses_path)
    loaders = [lambda p=p: read_scan(p) for p in paths]
    acc = accumulate(
        loaders,
        poses,
        settings.min_range,
        settings.max_range,
        settings.ground_band,
        settings.max_height,
        progress=tick("accumulate") if tick else None,
    )
    clusters = (lambda k, n: progress("clusters", k + 1, n)) if progress else None
    result = mine(acc, settings, clusters)
    sources = {
        "scans": str(scans_dir),
        "n_scans": total,
        "poses": source,
        "path_length_m": round(path_length(poses), 2),
    }
    summary = write_tree(
        out,
        paths,
        poses,
        result,
        settings,
        0,
        scan_files,
        sources,
        tick("write") if tick else None,
    )
    picture = Path(figure) if figure is not None else Path(out) / "mining.png"
    name = Path(scans_dir).resolve()
    name = name.parent.name if name.name == "scans" else name.name
    mining_figure(acc, result, picture, title=name)
    summary["figure"] = str(picture)
    return summary, acc, result
