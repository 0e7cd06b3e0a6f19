"""Static-object mining: the parked cars and vans of a posed, unlabelled scan sequence.

Steps: per scan remove the ground (:mod:`.ground`) and move the rest into scan 0's sensor
frame by the poses (:mod:`.accumulate`); cluster the points 0.3-2 m above the ground in bird's
eye view (:mod:`.clusters`); fit one box per cluster on the points of all its scans
(:mod:`.fit`); keep the car- and van-shaped boxes seen in enough scans; carry each box into
every scan by the inverse poses (:func:`tracklets`). Only objects that stay still through the
sequence are found: a moving car leaves a streak that fails the size tests, pedestrians and
cyclists are too small. Frames: boxes of :class:`MinedObject` are in scan 0's sensor frame
(metres, radians); those of :func:`tracklets` in each scan's own.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from mcstn.errors import DataError
from mcstn.geometry.boxes import carry_box, points_in_box
from mcstn.geometry.iou import bev_iou
from mcstn.mining.accumulate import Accumulated
from mcstn.mining.clusters import (
    PointIndex,
    connected_components,
    grid_cells,
    occupied_cells,
    split_cluster,
)
from mcstn.mining.fit import (
    Fit,
    ShapeLimits,
    fit_footprint,
    fit_yaw,
    judge,
    set_height,
    vehicle_class,
)
from mcstn.mining.stillness import probe_points, seen_through


class MiningError(DataError):
    """A sequence the miner refuses: poses that do not align its scans, or too few objects."""


@dataclass(frozen=True)
class MiningSettings:
    """The miner's knobs (metres unless named). ``band``: heights above the ground clustered;
    ``cell``: the bird's-eye grid; a cell counts when it holds ``cell_points`` points of
    ``cell_scans`` scans. An object is kept when its box holds ``min_points`` points in at
    least ``min_scans`` scans; a tracklet is a run of scans where it holds ``min_points``
    (runs shorter than ``min_track_frames`` dropped). ``min_objects``: fewer found is an
    error; ``min_alignment``: the median share of a scan's voxels that meet the previous
    scan's (:func:`~mcstn.mining.accumulate.alignment_share`) below which the poses are
    refused; ``max_overlap``: the bird's-eye IoU above which the box with fewer points goes."""

    min_range: float = 2.5
    max_range: float = 60.0
    ground_band: float = 0.2
    max_height: float = 3.5
    band: tuple[float, float] = (0.3, 2.0)
    cell: float = 0.2
    cell_points: int = 2
    cell_scans: int = 2
    min_points: int = 10
    min_scans: int = 10
    min_track_frames: int = 3
    min_objects: int = 1
    min_alignment: float = 0.8
    max_overlap: float = 0.1
    max_area: float = 150.0  # m^2, clusters larger than this (bird's-eye) are not fitted
    max_span: float = 30.0  # m, nor clusters longer than this
    fit_range: float = 30.0  # m, boxes are fitted on the points seen from within this range ...
    fit_points: int = 1000  # ... or on this many nearest seen, when fewer
    # stillness (free space seen through the box, :mod:`.stillness`): a scan sees the box empty
    # when >= still_free_share of >= still_probes decided probes are free; an object seen empty
    # in >= max(still_min_empty, still_max_empty x the scans that decide) scans is not still
    still_probes: int = 15
    still_free_share: float = 0.5
    still_min_empty: int = 3
    still_max_empty: float = 0.1
    max_seen_through: float = 0.25  # the share of all decided probes free: porous, or a bad box
    limits: ShapeLimits = field(default_factory=ShapeLimits)


@dataclass
class MinedObject:
    """One still car or van: ``box`` (7,) in scan 0's frame, its class, ``counts`` (T,) the
    points its box holds in each scan, and the fit's measurements."""

    box: np.ndarray
    cls: str
    counts: np.ndarray
    fit: Fit


@dataclass
class MiningResult:
    """The objects found, the rejected clusters by reason, and the alignment measure."""

    objects: list[MinedObject]
    rejected: dict[str, int]
    alignment: float
    clusters: int
    rejected_fits: list[Fit] = field(default_factory=list)  # fitted, then rejected


def check_alignment(acc: Accumulated, settings: MiningSettings) -> float:
    """The median alignment share of consecutive scans; :class:`MiningError` below
    ``settings.min_alignment``, naming the worst scans."""
    if not len(acc.alignment):
        return 1.0
    median = float(np.median(acc.alignment))
    if median < settings.min_alignment:
        worst = np.argsort(acc.alignment)[:3] + 1
        raise MiningError(
            f"the poses do not align the scans: a median {median:.2f} of each scan's points "
            f"meet the previous scan's within {0.2 * 1.5:.1f} m (at least "
            f"{settings.min_alignment:.2f} expected; worst at scans "
            f"{', '.join(str(int(i)) for i in worst)}); check that the poses belong to these "
            "scans, are in scan order and take scan i's sensor frame into scan 0's (not the "
            "inverse, not a camera frame)"
        )
    return median


def _clusters(acc: Accumulated, settings: MiningSettings) -> tuple[np.ndarray, np.ndarray]:
    """(indices of the banded points, their cluster label (-1: none))."""
    band = np.flatnonzero((acc.height >= settings.band[0]) & (acc.height <= settings.band[1]))
    if not len(band):
        return band, np.zeros(0, dtype=np.int64)
    flat, _, shape = grid_cells(acc.xyz[band, :2], settings.cell)
    mask = occupied_cells(
        flat, acc.scan[band], shape[0] * shape[1], settings.cell_points, settings.cell_scans
    )
    labels = connected_components(mask.reshape(shape)).ravel()
    return band, labels[flat]


def _nearest_views(acc: Accumulated, idx: np.ndarray, settings: MiningSettings) -> np.ndarray:
    """The points ``idx`` seen from within ``settings.fit_range`` m of their sensor, or the
    ``settings.fit_points`` nearest seen when fewer: far views are sparse and their heights
    noisier (the ground under a far object is seen worse)."""
    r = np.hypot(*(acc.xyz[idx, :2] - acc.sensors[acc.scan[idx], :2]).T)
    if not len(r):
        return idx
    cut = max(settings.fit_range, float(np.sort(r)[min(settings.fit_points, len(r)) - 1]))
    return idx[r <= cut]


def _fit_cluster(
    acc: Accumulated, index: PointIndex, members: np.ndarray, settings: MiningSettings
) -> tuple[Fit, np.ndarray]:
    """Fit and judge one cluster (``members``: indices of its banded points) on its nearest
    views (:func:`_nearest_views`); also the indices of the points (all views, all heights)
    in the box grown by 0.1 m."""
    xy_all = acc.xyz[members, :2].astype(np.float64)
    members = _nearest_views(acc, members, settings)
    xy = acc.xyz[members, :2].astype(np.float64)
    seen_from = acc.sensors[np.unique(acc.scan[members]), :2].mean(0)
    fit = fit_footprint(xy, seen_from, settings.limits)
    lo, hi = xy_all.min(0) - 1.0, xy_all.max(0) + 1.0
    near = index.window(lo[0], hi[0], lo[1], hi[1])
    close = _nearest_views(acc, near, settings)
    sensors = acc.sensors[acc.scan[close]]
    fit = set_height(fit, acc.xyz[close], acc.height[close], settings.limits, sensors)
    grown = points_in_box(acc.xyz[near], fit.box, margin=(0.1, 0.1, 0.1))
    fit.points = int(grown.sum())
    return judge(fit, settings.limits), near[grown]


def _object(
    acc: Accumulated, index: PointIndex, members: np.ndarray, settings: MiningSettings
) -> MinedObject | Fit:
    """The object of one (split) cluster, or its rejected fit (``reason`` set)."""
    if len(members) < settings.limits.min_points // 2:
        return Fit(np.zeros(7), (0.0, 0.0), 0.0, len(members), "few points")
    fit, inside = _fit_cluster(acc, index, members, settings)
    counts = np.bincount(acc.scan[inside], minlength=acc.n_scans)[: acc.n_scans]
    if fit.reason is None and int((counts >= settings.min_points).sum()) < settings.min_scans:
        fit.reason = "few scans"
    if fit.reason is None and acc.images is not None:
        ground = fit.box[2] - fit.box[5] / 2 - settings.limits.bottom_gap
        free, blocked = seen_through(probe_points(fit.box, ground), acc.poses, acc.images)
        fit.extra["free"], fit.extra["blocked"] = free, blocked
        viewed = free + blocked >= settings.still_probes
        empty = viewed & (free > settings.still_free_share * (free + blocked))
        fit.extra["empty_scans"] = int(empty.sum())
        seen = float(free[viewed].sum() / max((free + blocked)[viewed].sum(), 1))
        fit.extra["seen_through"] = seen
        if empty.sum() >= max(settings.still_min_empty, settings.still_max_empty * viewed.sum()):
            fit.reason = "not still"
        elif seen > settings.max_seen_through:
            fit.reason = "seen through"
    if fit.reason is not None:
        return fit
    return MinedObject(fit.box, vehicle_class(fit.box), counts, fit)


def find_objects(acc: Accumulated, settings: MiningSettings, progress=None) -> MiningResult:
    """The still cars and vans among the accumulated points (scan 0's frame), boxes that
    overlap a fuller one removed. ``progress(k, K)`` after each cluster."""
    band, labels = _clusters(acc, settings)
    rejected: Counter[str] = Counter()
    n_clusters = int(labels.max()) + 1 if len(labels) else 0
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(n_clusters + 1))
    index = PointIndex(acc.xyz[:, :2], 0.5)
    kept: list[MinedObject] = []
    rejected_fits: list[Fit] = []
    for k in range(n_clusters):
        members = band[order[bounds[k] : bounds[k + 1]]]
        if progress is not None:
            progress(k, n_clusters)
        if len(members) < settings.limits.min_points // 2:
            rejected["few points"] += 1
            continue
        span = acc.xyz[members, :2].max(0) - acc.xyz[members, :2].min(0)
        if float(np.prod(span)) > settings.max_area or float(span.max()) > settings.max_span:
            rejected["large"] += 1
            continue
        xy = acc.xyz[members, :2].astype(np.float64)
        limits = settings.limits
        for part in split_cluster(xy, fit_yaw, (limits.length[1], limits.width[1])):
            obj = _object(acc, index, members[part], settings)
            if isinstance(obj, MinedObject):
                kept.append(obj)
            else:
                rejected[obj.reason] += 1
                rejected_fits.append(obj)
    objects = _suppress(kept, settings.max_overlap, rejected)
    return MiningResult(objects, dict(rejected), float("nan"), n_clusters, rejected_fits)


def _suppress(objects: list[MinedObject], max_overlap: float, rejected: Counter) -> list:
    """Drop each box overlapping (bird's-eye IoU > ``max_overlap``) one with more points;
    the rest sorted by x then y in scan 0's frame."""
    objects = sorted(objects, key=lambda o: -o.fit.points)
    out: list[MinedObject] = []
    for obj in objects:
        if out and float(np.max(bev_iou(np.stack([o.box for o in out]), obj.box))) > max_overlap:
            rejected["overlap"] += 1
            continue
        out.append(obj)
    return sorted(out, key=lambda o: (round(float(o.box[0]), 2), float(o.box[1])))


def mine(acc: Accumulated, settings: MiningSettings | None = None, progress=None) -> MiningResult:
    """Check the poses' alignment, find the objects, and refuse (:class:`MiningError`, with
    the count and what to check) a sequence with fewer than ``settings.min_objects``."""
    settings = settings or MiningSettings()
    alignment = check_alignment(acc, settings)
    result = find_objects(acc, settings, progress)
    result.alignment = alignment
    if len(result.objects) < settings.min_objects:
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(result.rejected.items())) or "none"
        raise MiningError(
            f"found {len(result.objects)} still cars or vans (at least {settings.min_objects} "
            f"wanted) among {result.clusters} clusters (rejected: {reasons}); check that the "
            "sequence shows parked vehicles within the range, that the scans are in metres "
            "in the sensor frame with z up, and --min-scans / --min-points"
        )
    return result


def box_in_scan(box: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """A box (7,) of scan 0's frame carried into the scan of ``pose`` (4, 4; that scan's
    frame into scan 0's) by its inverse; yaw from the carried heading (pitch/roll ignored)."""
    return carry_box(box, np.linalg.inv(pose))


def tracklets(
    result: MiningResult, poses: np.ndarray, settings: MiningSettings | None = None
) -> list[tuple[int, int, str, np.ndarray, int]]:
    """``(frame, track_id, class, box, object)`` rows (box (7,) in that scan's sensor frame;
    ``object`` the index into ``result.objects``): each object's runs of consecutive scans in
    which its box holds >= ``min_points`` points, one track id per run of at least
    ``min_track_frames`` scans (so a tracklet starts at a scan where the object is visible)."""
    settings = settings or MiningSettings()
    rows = []
    track_id = 0
    for index, obj in enumerate(result.objects):
        visible = obj.counts >= settings.min_points
        edges = np.flatnonzero(np.diff(np.concatenate([[0], visible.astype(np.int8), [0]])))
        for start, stop in zip(edges[::2], edges[1::2]):
            if stop - start < settings.min_track_frames:
                continue
            for frame in range(int(start), int(stop)):
                box = box_in_scan(obj.box, poses[frame])
                rows.append((frame, track_id, obj.cls, box, index))
            track_id += 1
    return rows
