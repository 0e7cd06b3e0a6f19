"""The zero-motion diagnostic: one tracking step on the very scan the template came from,
and the "next scan" step that tests what the tracker learns from the first frame.

For every labelled object of the chosen frames with at least ``min_points`` scan points inside
its box: template = the true box's crop of that scan, start (the previous box) = the true box
or a seeded displaced copy of it, and one tracking step on THE SAME scan. A tracker that
understands the points keeps the true box (zero offset) or returns to it (displaced).
"Next scan": the tracker starts on that scan and box (the network calibrated there when asked,
design §3.3), then steps once from the object's true box in the next labelled scan of its
tracklet; the error is against that scan's true box. Errors: :mod:`diagnose_errors`.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from mcstn.config import ExperimentConfig
from mcstn.errors import ConfigError
from mcstn.evaluation.diagnose_errors import SETTINGS, case_rows, step_errors, summarize_errors
from mcstn.geometry import apply_offset, count_in_box
from mcstn.tracking.lockstep import scan_time, tracklet_seed
from mcstn.tracking.pipeline import Pipeline, restart_from
from mcstn.tracking.stages import only_stages
from mcstn.tracking.state import check_points
from mcstn.tracking.tracker import Tracker

NETWORK = "MCSTN"
CALIBRATED = "MCSTN + calibration"
TEST_TIME = "MCSTN, test-time defaults"  # calibration, registration beside the network, ...


@dataclass
class DiagnosticOptions:
    """What the diagnostic looks at and how it displaces the starts."""

    frames: Sequence[int] | None = None  # scene frame indices (every scene); None: all
    max_frames: int | None = None  # evenly spread (scene, frame) scans kept at most
    min_points: int = 20  # scan points strictly inside the true box, at least
    offsets: int = 2  # displaced starts per object
    offset_sigma: tuple[float, float, float, float] = (0.5, 0.5, 0.1, 5.0)  # x y z (m), yaw (°)
    seed: int = 0
    next_scan: bool = True  # also step from the true box in each object's next scan


@dataclass
class DiagnosticObject:
    """One labelled object of one scan."""

    tracklet: object  # mcstn.data.tracklets.Tracklet
    index: int  # into tracklet.frames
    box: np.ndarray  # (7,) true box, sensor frame
    points: int  # scan points strictly inside the box
    key: tuple  # (scene, frame) of its scan
    time: float | None = None  # seconds, of its scan where the dataset records it


@dataclass
class DiagnosticCase:
    """One tracking step to run: an object and the box it starts from."""

    obj: DiagnosticObject  # the object and scan the tracker starts on
    start: np.ndarray  # (7,) previous box, sensor frame
    offset_index: int  # 0: the true box; 1..N: displaced
    target: DiagnosticObject | None = None  # "next scan": the object one labelled scan later

    @property
    def name(self) -> str:
        suffix = "/next" if self.target is not None else ""
        return f"{self.obj.tracklet.id}/{self.obj.key[1]}/{self.offset_index}{suffix}"

    @property
    def truth(self) -> np.ndarray:
        """The true box (7,) the step's prediction is scored against."""
        return (self.target or self.obj).box

    @property
    def scan_key(self) -> tuple:
        """The (scene, frame) of the scan the step runs on."""
        return (self.target or self.obj).key

    @property
    def times(self) -> tuple[float | None, float | None]:
        """(start scan, step scan) times of a next-scan case; (None, None) otherwise (one scan:
        no time passes)."""
        if self.target is None:
            return None, None
        return self.obj.time, self.target.time

    @property
    def setting(self) -> str:
        if self.target is not None:
            return "next_scan"
        return "displaced" if self.offset_index else "zero_offset"


def parse_index_list(spec: str | None) -> list[int] | None:
    """``"0,10,20-22"`` -> [0, 10, 20, 21, 22]; None or "" -> None."""
    if spec is None or not str(spec).strip():
        return None
    out: list[int] = []
    try:
        for part in str(spec).split(","):
            part = part.strip()
            if "-" in part[1:]:
                lo, hi = part.split("-", 1)
                out.extend(range(int(lo), int(hi) + 1))
            elif part:
                out.append(int(part))
    except ValueError:
        raise ConfigError(
            f"--frames {spec!r}: use frame indices and ranges like 0,10,20-25"
        ) from None
    return sorted(set(out))


def _scene_order(key: tuple) -> tuple:
    scene = key[0]
    return (0, scene, "") if isinstance(scene, (int, np.integer)) else (1, 0, str(scene))


def select_frame_keys(dataset, options: DiagnosticOptions) -> list[tuple]:
    """The (scene, frame) scans to test: labelled, in ``options.frames`` when given, at most
    ``options.max_frames`` of them (evenly spread, deterministic)."""
    keys = {(t.scene, f) for t in dataset.tracklets for f in t.frames}
    if options.frames is not None:
        wanted = set(options.frames)
        keys = {k for k in keys if k[1] in wanted}
    ordered = sorted(keys, key=lambda k: (_scene_order(k), k[1]))
    if options.max_frames is not None and len(ordered) > options.max_frames:
        pick = np.linspace(0, len(ordered) - 1, max(options.max_frames, 1)).round().astype(int)
        ordered = [ordered[i] for i in sorted(set(pick.tolist()))]
    return ordered


def _scan(dataset, tracklet, index: int, scans: dict) -> np.ndarray:
    key = (tracklet.scene, tracklet.frames[index])
    if key not in scans:
        raw = dataset.load_points(tracklet, index)
        scans[key] = check_points(raw) if len(raw) else np.zeros((0, 3), np.float32)
    return scans[key]


def collect_objects(
    dataset, keys: Iterable[tuple], min_points: int, next_scan: bool = False
) -> tuple[list[DiagnosticObject], dict[tuple, np.ndarray], dict[int, DiagnosticObject]]:
    """The labelled objects of the scans ``keys`` with at least ``min_points`` points inside
    their true box, those scans ((N, 3) float32, sensor frame) by key, and (with
    ``next_scan``) each object's next labelled frame by ``id(object)`` where it too holds
    ``min_points``."""
    chosen = set(keys)
    scans: dict[tuple, np.ndarray] = {}
    objects, following = [], {}
    for tracklet in dataset.tracklets:
        for index, frame in enumerate(tracklet.frames):
            if (tracklet.scene, frame) not in chosen:
                continue
            obj = _object(dataset, tracklet, index, scans, min_points)
            if obj is None:
                continue
            objects.append(obj)
            if next_scan and index + 1 < len(tracklet.frames):
                later = _object(dataset, tracklet, index + 1, scans, min_points)
                if later is not None:
                    following[id(obj)] = later
    return objects, scans, following


def _object(dataset, tracklet, index, scans, min_points) -> DiagnosticObject | None:
    scan = _scan(dataset, tracklet, index, scans)
    box = tracklet.boxes[index]
    count = count_in_box(scan, box)
    if count < min_points:
        return None
    key = (tracklet.scene, tracklet.frames[index])
    return DiagnosticObject(
        tracklet, index, box.copy(), count, key, scan_time(dataset, tracklet, index)
    )


def make_cases(
    objects: Sequence[DiagnosticObject],
    options: DiagnosticOptions,
    following: Mapping[int, DiagnosticObject] | None = None,
) -> list:
    """Each object from its true box, then from ``options.offsets`` displaced boxes: offsets
    drawn N(0, sigma) in the true box's frame, seeded by the seed, tracklet and frame; then
    each object with a next scan in ``following`` (by ``id``) from that scan's true box."""
    sigma = np.asarray(options.offset_sigma, dtype=np.float64)
    sigma = np.array([sigma[0], sigma[1], sigma[2], np.radians(sigma[3])])
    cases = []
    for obj in objects:
        cases.append(DiagnosticCase(obj, obj.box.copy(), 0))
        if options.offsets <= 0:
            continue
        crc = zlib.crc32(str(obj.tracklet.id).encode())
        rng = np.random.default_rng([options.seed, crc, int(obj.key[1])])
        starts = apply_offset(obj.box, rng.normal(size=(options.offsets, 4)) * sigma)
        cases.extend(DiagnosticCase(obj, start, k + 1) for k, start in enumerate(starts))
    for obj in objects:
        later = (following or {}).get(id(obj))
        if later is not None:
            cases.append(DiagnosticCase(obj, later.box.copy(), 0, later))
    return cases


def network_boxes(
    model: torch.nn.Module,
    cfg: ExperimentConfig,
    cases: Sequence[DiagnosticCase],
    scans: Mapping[tuple, np.ndarray],
    device: str | torch.device = "cpu",
    calibrated: bool = False,
) -> np.ndarray:
    """MCSTN's box (B, 7) after one step per case, ``cfg.eval.batch_size`` cases per pipeline
    step (:mod:`mcstn.tracking.pipeline`) with no stage but the empty search region's
    fallback as configured. Template = the true box's crop (first and previous template
    alike); search region around the case's start in the case's scan. ``calibrated``:
    first-frame calibration too (design §3.3), on the next-scan cases only (the others,
    which calibration would solve by construction, are NaN: not measured)."""
    kept = {"empty_search", "calibration"} if calibrated else {"empty_search"}
    pipeline = Pipeline(model, cfg, device, only_stages(cfg.tracker, kept))
    batch = max(int(cfg.eval.batch_size), 1)
    out = np.full((len(cases), 7), np.nan)
    measured = [i for i, c in enumerate(cases) if not calibrated or c.target is not None]
    for begin in range(0, len(measured), batch):
        chunk = [cases[i] for i in measured[begin : begin + batch]]
        states = _started(pipeline, chunk, scans, cfg.tracker.seed)
        times = [case.times[1] for case in chunk]
        results = pipeline.step(states, [scans[case.scan_key] for case in chunk], times)
        out[measured[begin : begin + batch]] = [result.box for result in results]
    return out


def _started(pipeline: Pipeline, cases, scans, seed: int) -> list:
    """The pipeline's objects of ``cases``: started on each case's object and scan, then
    restarted from the case's start box."""
    states = pipeline.start(
        [scans[case.obj.key] for case in cases],
        [case.obj.box for case in cases],
        [tracklet_seed(seed, case.name) for case in cases],
        [case.times[0] for case in cases],
    )
    for state, case in zip(states, cases):
        restart_from(state, case.start)
    return states


def tracker_boxes(
    model: torch.nn.Module,
    cfg: ExperimentConfig,
    cases: Sequence[DiagnosticCase],
    scans: Mapping[tuple, np.ndarray],
    device: str | torch.device = "cpu",
) -> np.ndarray:
    """The :class:`Tracker`'s box (B, 7) with every test-time stage ``cfg.tracker`` enables
    (design §3.2), on the next-scan cases only (NaN elsewhere): started on the case's object
    in its scan, restarted from the true box in the next scan (every stage too), one step
    there."""
    tracker = Tracker(model, cfg, device)
    out = np.full((len(cases), 7), np.nan)
    for i, case in enumerate(cases):
        if case.target is None:
            continue
        seed = tracklet_seed(cfg.tracker.seed, case.name)
        start_time, step_time = case.times
        tracker.init(scans[case.obj.key], case.obj.box, seed=seed, timestamp=start_time)
        tracker.restart_from(case.start)
        out[i] = tracker.track(scans[case.scan_key], step_time).box
    return out


def baseline_boxes(
    make_tracker: Callable[[], object],
    cases: Sequence[DiagnosticCase],
    scans: Mapping[tuple, np.ndarray],
    seed: int = 0,
) -> np.ndarray:
    """A non-learned tracker's box (B, 7) after one step per case: ``init`` on the true box,
    ``restart_from`` the start when displaced or in the next scan, ``track`` on the case's
    scan."""
    out = []
    for case in cases:
        tracker = make_tracker()
        tracker.init(scans[case.obj.key], case.obj.box, seed=tracklet_seed(seed, case.name))
        if case.offset_index or case.target is not None:
            tracker.restart_from(case.start)
        out.append(tracker.track(scans[case.scan_key]).box)
    return np.array(out, dtype=np.float64).reshape(-1, 7)


BoxPredictor = Callable[[Sequence[DiagnosticCase], Mapping[tuple, np.ndarray]], np.ndarray]


def diagnose_dataset(
    dataset,
    methods: Mapping[str, BoxPredictor],
    options: DiagnosticOptions,
    iou_mode: str = "exact",
) -> tuple[dict, list[dict]]:
    """Run every method on the dataset's cases; returns (per-class summary, per-case rows).

    Summary: ``{category: {"objects", "scans", "frames", "zero_offset": {method: summary},
    "displaced": {...}, "next_scan": {...}}}`` with the summaries of
    :func:`~mcstn.evaluation.diagnose_errors.summarize_errors`."""
    keys = select_frame_keys(dataset, options)
    objects, scans, following = collect_objects(
        dataset, keys, options.min_points, options.next_scan
    )
    cases = make_cases(objects, options, following)
    category = np.array([c.obj.tracklet.category for c in cases], dtype=object)
    setting_of = np.array([c.setting for c in cases], dtype=object)
    true = np.array([c.truth for c in cases]).reshape(-1, 7)
    summary: dict = {}
    for cat in sorted(set(category.tolist())):
        members = [o for o in objects if o.tracklet.category == cat]
        summary[cat] = {
            "objects": len(members),
            "scans": len({o.key for o in members}),
            "frames": [list(k) for k in sorted({o.key for o in members}, key=_scene_order)],
            **{setting: {} for setting in SETTINGS},
        }
    rows: list[dict] = []
    for name, predict in methods.items():
        pred = predict(cases, scans) if cases else np.zeros((0, 7))
        errors = step_errors(pred, true, iou_mode)
        for cat in summary:
            for setting in SETTINGS:
                keep = (category == cat) & (setting_of == setting)
                part = {k: v[keep] for k, v in errors.items()}
                if keep.any() and not np.isfinite(part["iou3d"]).any():
                    continue  # the method does not measure this setting
                summary[cat][setting][name] = summarize_errors(part)
        rows.extend(case_rows(name, cases, errors))
    return summary, rows
