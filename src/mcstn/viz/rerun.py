"""Rerun recordings (``.rrd``, the ``[viz]`` extra: rerun-sdk) of tracking runs, for the Rerun
viewer (``rerun FILE.rrd``). Everything is in the sensor frame (metres, z up) on a ``frame``
timeline (the scan's frame index in its sequence):

* ``world/scans/<scene>``: the scan, subsampled to at most ``max_scan_points`` points;
* ``world/tracklets/<id>/search``: the search region's points around the previous prediction;
* ``world/tracklets/<id>/template``: the template's points (first box + previous prediction),
  placed at the previous prediction;
* ``world/tracklets/<id>/ground_truth`` and ``world/tracklets/<id>/<method>``: ``Boxes3D``,
  coloured by method;
* ``metrics/<id>/<method>/{score,iou,centre_error}``: scalar time series.

rerun-sdk is imported only here, lazily; its opt-in telemetry stays off.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from mcstn.errors import ConfigError
from mcstn.geometry import (
    CropSettings,
    as_boxes,
    crop_search_region,
    crop_template,
    points_from_box_frame,
    size_scales,
)

MAX_SCAN_POINTS = 20_000  # scan points kept per frame (a bounded recording)
DEFAULT_CROPS = CropSettings()  # design §1 numbers; runs pass their configured ones
GROUND_TRUTH = "ground_truth"
COLOURS = {GROUND_TRUTH: (40, 200, 70), "MCSTN": (235, 60, 50)}
PALETTE = [(60, 130, 240), (250, 170, 30), (180, 80, 220), (20, 190, 200), (240, 110, 180)]
SCAN_COLOUR, SEARCH_COLOUR, TEMPLATE_COLOUR = (150, 150, 150), (255, 215, 0), (0, 220, 255)


def import_rerun():
    """The ``rerun`` module, with its telemetry off; a clear error when it is not installed."""
    os.environ["TELEMETRY_ENABLED"] = "false"  # rerun-sdk's opt-in OpenTelemetry export
    try:
        import rerun
    except ImportError:
        raise ConfigError(
            "Rerun recordings need rerun-sdk: pip install -e '.[viz]' (or pip install rerun-sdk)"
        ) from None
    return rerun


def method_colour(method: str, index: int) -> tuple[int, int, int]:
    """The colour of a method's boxes: fixed for ground truth and MCSTN, else a palette."""
    return COLOURS.get(method, PALETTE[index % len(PALETTE)])


def box_fields(boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``Boxes3D`` fields of boxes (N, 7): centres (N, 3), half sizes (N, 3) along the box's
    length, width, height axes, and yaw (N,) radians about +z."""
    boxes = as_boxes(boxes).reshape(-1, 7)
    return boxes[:, :3], boxes[:, [4, 3, 5]] / 2, boxes[:, 6]


def subsample(points: np.ndarray, max_points: int, seed: int = 0) -> np.ndarray:
    """At most ``max_points`` rows of ``points`` (a fixed random subset, in scan order)."""
    if len(points) <= max_points:
        return points
    keep = np.random.default_rng(seed).choice(len(points), size=max_points, replace=False)
    return points[np.sort(keep)]


class Recording:
    """A ``.rrd`` file being written: a Rerun recording stream saved to ``path``."""

    def __init__(self, path: str | Path, max_scan_points: int = MAX_SCAN_POINTS) -> None:
        self.rr = import_rerun()
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.max_scan_points = int(max_scan_points)
        self.stream = self.rr.RecordingStream("mcstn", send_properties=False)
        self.stream.save(self.path, default_blueprint=self._layout())
        self.stream.log("world", self.rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._scans: set[tuple[str, int]] = set()

    def _layout(self):
        """One 3D view of ``world`` beside one plot of every ``metrics`` series."""
        rrb = self.rr.blueprint
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial3DView(origin="/world", name="scans and boxes"),
                rrb.TimeSeriesView(origin="/metrics", name="score, IoU, centre error (m)"),
                column_shares=[3, 2],
            ),
            collapse_panels=True,
        )

    def at(self, frame: int) -> None:
        """Log what follows at ``frame`` on the ``frame`` timeline."""
        self.stream.set_time("frame", sequence=int(frame))

    def scan(self, scene: str, frame: int, points: np.ndarray) -> None:
        """The scan of ``scene`` at ``frame`` (once, however many tracklets share it)."""
        if (scene, frame) in self._scans:
            return
        self._scans.add((scene, frame))
        xyz = subsample(np.asarray(points)[:, :3], self.max_scan_points, seed=frame)
        self.points(f"world/scans/{scene}", xyz, SCAN_COLOUR, 0.03)

    def points(self, entity: str, xyz: np.ndarray, colour, radius: float) -> None:
        self.stream.log(entity, self.rr.Points3D(xyz, colors=[colour], radii=[radius]))

    def boxes(self, entity: str, boxes: np.ndarray, colour, label: str) -> None:
        centres, halves, yaws = box_fields(boxes)
        turns = [self.rr.RotationAxisAngle(axis=(0, 0, 1), radians=float(y)) for y in yaws]
        self.stream.log(
            entity,
            self.rr.Boxes3D(
                centers=centres,
                half_sizes=halves,
                rotation_axis_angles=turns,
                colors=[colour],
                labels=[label] * len(centres),
                show_labels=False,  # many boxes: labels on hover only
            ),
        )

    def scalar(self, entity: str, value: float) -> None:
        if value is not None and np.isfinite(value):
            self.stream.log(entity, self.rr.Scalars(float(value)))

    def clear(self, entities: Iterable[str]) -> None:
        """Nothing of ``entities`` shows from now on (until logged again)."""
        for entity in entities:
            self.stream.log(entity, self.rr.Clear(recursive=False))

    def close(self) -> Path:
        """Flush and close the file; returns its path."""
        self.stream.flush()
        self.stream.disconnect()
        return self.path


def log_tracklet(
    recording: Recording,
    name: str,
    scene: str,
    frames: Iterable[int],
    load_scan: Callable[[int], np.ndarray],
    methods: dict[str, dict[str, np.ndarray | None]],
    ground_truth: np.ndarray | None = None,
    settings: CropSettings = DEFAULT_CROPS,
    clear_after: bool = False,
) -> int:
    """Log one tracklet: per frame its scan, search region, template, boxes and metrics.

    ``methods``: ``{method: {"boxes": (N, 7), "score"/"iou"/"centre_error": (N,) or None}}``;
    the first method's boxes drive the search region and template (the tracker's own crops,
    without its random sampling). ``load_scan(i)`` gives frame ``i``'s points (N, >=3).
    ``clear_after``: hide the tracklet after its last frame (when its scene goes on).
    Returns the number of frames logged."""
    frames = [int(f) for f in frames]
    primary = as_boxes(next(iter(methods.values()))["boxes"]).reshape(-1, 7)
    first_template = previous_template = None
    base = f"world/tracklets/{name}"
    for i, frame in enumerate(frames):
        scan = np.asarray(load_scan(i))
        recording.at(frame)
        recording.scan(scene, frame, scan)
        if i == 0:
            first_template = previous_template = crop_template(scan, primary[0], settings)
            recording.points(
                f"{base}/template",
                _placed(first_template, primary[0], settings),
                TEMPLATE_COLOUR,
                0.05,
            )
        else:
            reference = primary[i - 1]
            region = crop_search_region(scan, reference, settings)
            recording.points(
                f"{base}/search", _placed(region, reference, settings), SEARCH_COLOUR, 0.05
            )
            template = np.concatenate([first_template, previous_template])
            recording.points(
                f"{base}/template", _placed(template, reference, settings), TEMPLATE_COLOUR, 0.05
            )
            previous_template = crop_template(scan, primary[i], settings)
        if ground_truth is not None:
            gt_colour = method_colour(GROUND_TRUTH, 0)
            recording.boxes(f"{base}/{GROUND_TRUTH}", ground_truth[i], gt_colour, GROUND_TRUTH)
        for k, (method, series) in enumerate(methods.items()):
            box = as_boxes(series["boxes"]).reshape(-1, 7)[i]
            recording.boxes(f"{base}/{method}", box, method_colour(method, k), method)
            for metric in ("score", "iou", "centre_error"):
                values = series.get(metric)
                if values is not None:
                    recording.scalar(f"metrics/{name}/{method}/{metric}", values[i])
    if frames and clear_after:  # nothing of a finished tracklet lingers in the viewer
        recording.at(frames[-1] + 1)
        parts = ["search", "template", *([GROUND_TRUTH] if ground_truth is not None else [])]
        recording.clear(f"{base}/{part}" for part in [*parts, *methods])
    return len(frames)


def _placed(local: np.ndarray, box: np.ndarray, settings: CropSettings) -> np.ndarray:
    """Canonical-frame points of ``box`` as the network sees them (design §1.1) back in the
    sensor frame."""
    local = np.asarray(local)[:, :3] / size_scales(box, settings)
    return points_from_box_frame(local, box).astype(np.float32)


def record_track(
    path: str | Path,
    scan_paths: list[Path],
    boxes: np.ndarray,
    scores: np.ndarray,
    settings: CropSettings = DEFAULT_CROPS,
    max_scan_points: int = MAX_SCAN_POINTS,
) -> Path:
    """The recording of an ``mcstn track`` run: scans read from ``scan_paths`` (frame i =
    the i-th file), predicted ``boxes`` (N, 7) and ``scores`` (N,); no ground truth."""
    from mcstn.data.scans import read_scan

    recording = Recording(path, max_scan_points)
    try:
        methods = {"MCSTN": {"boxes": np.asarray(boxes), "score": np.asarray(scores)}}
        load = lambda i: read_scan(scan_paths[i])  # noqa: E731
        log_tracklet(
            recording, "track", "scans", range(len(scan_paths)), load, methods, None, settings
        )
    finally:
        recording.close()
    return Path(path)


def record_evaluation(
    path: str | Path,
    results: dict,
    datasets: dict,
    settings: CropSettings = DEFAULT_CROPS,
    tracklet_ids: Iterable[str] | None = None,
    max_scan_points: int = MAX_SCAN_POINTS,
) -> dict[str, int]:
    """The recording of evaluations: ``results`` ``{method: EvaluationResult}`` (the first
    one's tracklets are recorded, every method's boxes where it has the tracklet), scans from
    ``datasets`` ``{category: dataset}``. Returns ``{tracklet id: frames logged}``."""
    primary = next(iter(results.values()))
    wanted = None if tracklet_ids is None else set(tracklet_ids)
    chosen = [t for t in primary.tracklets if wanted is None or t.tracklet_id in wanted]
    if wanted is not None and len(chosen) < len(wanted):
        missing = sorted(wanted - {t.tracklet_id for t in chosen})
        raise ConfigError(f"tracklets {', '.join(missing)} are not in the evaluation")
    scene_ends: dict[str, int] = {}  # the last recorded frame of each scene
    for result in chosen:
        last = int(np.max(result.frame_indices))
        scene_ends[str(result.scene)] = max(scene_ends.get(str(result.scene), last), last)
    recording = Recording(path, max_scan_points)
    logged = {}
    try:
        for result in chosen:
            dataset = datasets[result.category]
            tracklet = next((t for t in dataset.tracklets if t.id == result.tracklet_id), None)
            if tracklet is None:
                raise ConfigError(f"tracklet {result.tracklet_id} is not in the dataset split")
            methods = {}
            for method, evaluation in results.items():
                other = next(
                    (t for t in evaluation.tracklets if t.tracklet_id == result.tracklet_id), None
                )
                if other is not None:
                    methods[method] = _series(other, evaluation.iou_mode)
            load = lambda i, t=tracklet, d=dataset: d.load_points(t, i)  # noqa: E731
            logged[result.tracklet_id] = log_tracklet(
                recording,
                result.tracklet_id,
                str(result.scene),
                result.frame_indices,
                load,
                methods,
                result.gt_boxes,
                settings,
                clear_after=int(np.max(result.frame_indices)) < scene_ends[str(result.scene)],
            )
    finally:
        recording.close()
    return logged


def _series(result, iou_mode: str) -> dict[str, np.ndarray | None]:
    iou = result.iou_legacy if iou_mode == "legacy" else result.iou_exact
    return {
        "boxes": result.pred_boxes,
        "score": result.scores,
        "iou": iou,
        "centre_error": result.distances,
    }


def evaluation_datasets(result, cfg, split: str) -> dict:
    """``{category: dataset}`` of ``split`` for every category of an evaluation ``result``."""
    from mcstn.data.registry import build_dataset

    return {category: build_dataset(cfg.data, split, category) for category in result.categories}


def write_evaluation_recording(
    path: str | Path,
    results: dict,
    cfg,
    split: str,
    tracklet_ids: Iterable[str] | None = None,
    max_scan_points: int = MAX_SCAN_POINTS,
) -> Path:
    """:func:`record_evaluation` with the datasets and crop numbers of ``cfg`` (an
    ``ExperimentConfig``); prints one line and returns ``path``."""
    from mcstn.tracking.state import crop_settings

    primary = next(iter(results.values()))
    datasets = evaluation_datasets(primary, cfg, split)
    settings = crop_settings(cfg.tracker, cfg.model)
    logged = record_evaluation(path, results, datasets, settings, tracklet_ids, max_scan_points)
    print(f"wrote {path}: {len(logged)} tracklets, {sum(logged.values())} frames (rerun FILE)")
    return Path(path)


__all__ = [
    "MAX_SCAN_POINTS",
    "Recording",
    "box_fields",
    "evaluation_datasets",
    "import_rerun",
    "log_tracklet",
    "record_evaluation",
    "record_track",
    "subsample",
    "write_evaluation_recording",
]
