"""The zero-motion diagnostic: one tracking step on the very scan the template came from.

For every labelled object of the chosen frames with at least ``min_points`` scan points inside
its box: template = the true box's crop of that scan, start (the previous box) = the true box
or a seeded displaced copy of it, and one tracking step on THE SAME scan. A tracker that
understands the points keeps the true box (zero offset) or returns to it (displaced).

Errors are measured in the true box's canonical frame (metres): along its length (x) and width
(y) axes, ``*_error`` = mean absolute value, ``*_bias`` = mean signed value (prediction minus
truth); ``range_bias`` is the signed error along the sensor-to-object direction in the ground
plane (negative: towards the sensor); ``centre_error`` is the BEV centre distance.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from mcstn.config import ExperimentConfig
from mcstn.errors import ConfigError
from mcstn.geometry import apply_offset, boxes_to_box_frame, crop_template, iou3d, points_in_box
from mcstn.tracking.lockstep import tracklet_seed
from mcstn.tracking.state import TrackState, check_points, crop_settings, step_inputs
from mcstn.tracking.tracker import fallback_box, predict_boxes

NETWORK = "MCSTN"
SETTINGS = ("zero_offset", "displaced")
SUMMARY_KEYS = (
    "objects",
    "iou3d",
    "centre_error_m",
    "length_error_m",
    "length_bias_m",
    "width_error_m",
    "width_bias_m",
    "range_bias_m",
    "z_bias_m",
    "yaw_error_deg",
)


@dataclass
class DiagnosticOptions:
    """What the diagnostic looks at and how it displaces the starts."""

    frames: Sequence[int] | None = None  # scene frame indices (every scene); None: all
    max_frames: int | None = None  # evenly spread (scene, frame) scans kept at most
    min_points: int = 20  # scan points strictly inside the true box, at least
    offsets: int = 2  # displaced starts per object
    offset_sigma: tuple[float, float, float, float] = (0.5, 0.5, 0.1, 5.0)  # x y z (m), yaw (°)
    seed: int = 0


@dataclass
class DiagnosticObject:
    """One labelled object of one scan."""

    tracklet: object  # mcstn.data.tracklets.Tracklet
    index: int  # into tracklet.frames
    box: np.ndarray  # (7,) true box, sensor frame
    points: int  # scan points strictly inside the box
    key: tuple  # (scene, frame) of its scan


@dataclass
class DiagnosticCase:
    """One tracking step to run: an object and the box it starts from."""

    obj: DiagnosticObject
    start: np.ndarray  # (7,) previous box, sensor frame
    offset_index: int  # 0: the true box; 1..N: displaced

    @property
    def name(self) -> str:
        return f"{self.obj.tracklet.id}/{self.obj.key[1]}/{self.offset_index}"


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


def collect_objects(
    dataset, keys: Iterable[tuple], min_points: int
) -> tuple[list[DiagnosticObject], dict[tuple, np.ndarray]]:
    """The labelled objects of the scans ``keys`` with at least ``min_points`` points inside
    their true box, and those scans ((N, 3) float32, sensor frame) by key."""
    chosen = set(keys)
    scans: dict[tuple, np.ndarray] = {}
    objects = []
    for tracklet in dataset.tracklets:
        for index, frame in enumerate(tracklet.frames):
            key = (tracklet.scene, frame)
            if key not in chosen:
                continue
            if key not in scans:
                raw = dataset.load_points(tracklet, index)
                scans[key] = check_points(raw) if len(raw) else np.zeros((0, 3), np.float32)
            box = tracklet.boxes[index]
            count = int(points_in_box(scans[key], box).sum())
            if count >= min_points:
                objects.append(DiagnosticObject(tracklet, index, box.copy(), count, key))
    return objects, scans


def make_cases(objects: Sequence[DiagnosticObject], options: DiagnosticOptions) -> list:
    """Each object from its true box, then from ``options.offsets`` displaced boxes: offsets
    drawn N(0, sigma) in the true box's frame, seeded by the seed, tracklet and frame."""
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
    return cases


def network_boxes(
    model: torch.nn.Module,
    cfg: ExperimentConfig,
    cases: Sequence[DiagnosticCase],
    scans: Mapping[tuple, np.ndarray],
    device: str | torch.device = "cpu",
) -> np.ndarray:
    """MCSTN's box (B, 7) after one step per case, ``cfg.eval.batch_size`` cases per forward
    pass. Template = the true box's crop (first and previous template alike); search region
    around the case's start; the tracker's no-points policy applies."""
    settings = crop_settings(cfg.tracker, cfg.model)
    batch = max(int(cfg.eval.batch_size), 1)
    out = []
    for begin in range(0, len(cases), batch):
        states, inputs = [], []
        for case in cases[begin : begin + batch]:
            scan = scans[case.obj.key]
            template = crop_template(scan, case.obj.box, settings)
            state = TrackState(
                first_box=case.obj.box.copy(),
                first_template=template,
                previous_box=case.start.copy(),
                previous_template=template,
                rng=tracklet_seed(cfg.tracker.seed, case.name),
                history=[case.start.copy()],
            )
            states.append(state)
            inputs.append(step_inputs(state, scan, settings, cfg.model, cfg.tracker.min_points))
        boxes, _ = predict_boxes(model, cfg.model, inputs, device, cfg.tracker.precision)
        for state, step, box in zip(states, inputs, boxes):
            fallback = fallback_box(state, cfg.tracker.on_no_points) if step.no_points else None
            box = np.array(box if fallback is None else fallback, dtype=np.float64)
            box[3:6] = state.first_box[3:6]
            out.append(box)
    return np.array(out).reshape(-1, 7)


def baseline_boxes(
    make_tracker: Callable[[], object],
    cases: Sequence[DiagnosticCase],
    scans: Mapping[tuple, np.ndarray],
    seed: int = 0,
) -> np.ndarray:
    """A non-learned tracker's box (B, 7) after one step per case: ``init`` on the true box,
    ``restart_from`` the start when displaced, ``track`` on the same scan."""
    out = []
    for case in cases:
        scan = scans[case.obj.key]
        tracker = make_tracker()
        tracker.init(scan, case.obj.box, seed=tracklet_seed(seed, case.name))
        if case.offset_index:
            tracker.restart_from(case.start)
        out.append(tracker.track(scan).box)
    return np.array(out, dtype=np.float64).reshape(-1, 7)


def step_errors(pred: np.ndarray, true: np.ndarray, iou_mode: str = "exact") -> dict:
    """Per-case errors (each (B,)) of predicted boxes against the true boxes (see module)."""
    local = boxes_to_box_frame(pred, true)
    radial = true[:, :2] / np.maximum(np.linalg.norm(true[:, :2], axis=1, keepdims=True), 1e-9)
    yaw = np.abs(local[:, 6])
    return {
        "iou3d": iou3d(pred, true, iou_mode),
        "centre_error_m": np.hypot(local[:, 0], local[:, 1]),
        "length_m": local[:, 0],
        "width_m": local[:, 1],
        "range_m": np.sum((pred[:, :2] - true[:, :2]) * radial, axis=1),
        "z_m": local[:, 2],
        "yaw_error_deg": np.degrees(np.minimum(yaw, np.pi - yaw)),  # a half turn is no error
    }


def summarize_errors(errors: Mapping[str, np.ndarray]) -> dict:
    """Means over the cases of :func:`step_errors` (keys: :data:`SUMMARY_KEYS`)."""
    n = len(errors["iou3d"])
    if n == 0:
        return {"objects": 0, **{k: None for k in SUMMARY_KEYS[1:]}}

    def mean(values) -> float:
        return float(np.mean(values))

    return {
        "objects": n,
        "iou3d": mean(errors["iou3d"]),
        "centre_error_m": mean(errors["centre_error_m"]),
        "length_error_m": mean(np.abs(errors["length_m"])),
        "length_bias_m": mean(errors["length_m"]),
        "width_error_m": mean(np.abs(errors["width_m"])),
        "width_bias_m": mean(errors["width_m"]),
        "range_bias_m": mean(errors["range_m"]),
        "z_bias_m": mean(errors["z_m"]),
        "yaw_error_deg": mean(errors["yaw_error_deg"]),
    }


BoxPredictor = Callable[[Sequence[DiagnosticCase], Mapping[tuple, np.ndarray]], np.ndarray]


def diagnose_dataset(
    dataset,
    methods: Mapping[str, BoxPredictor],
    options: DiagnosticOptions,
    iou_mode: str = "exact",
) -> tuple[dict, list[dict]]:
    """Run every method on the dataset's cases; returns (per-class summary, per-case rows).

    Summary: ``{category: {"objects", "scans", "frames", "zero_offset": {method: summary},
    "displaced": {method: summary}}}`` with the summaries of :func:`summarize_errors`."""
    keys = select_frame_keys(dataset, options)
    objects, scans = collect_objects(dataset, keys, options.min_points)
    cases = make_cases(objects, options)
    category = np.array([c.obj.tracklet.category for c in cases], dtype=object)
    displaced = np.array([c.offset_index > 0 for c in cases], dtype=bool)
    true = np.array([c.obj.box for c in cases]).reshape(-1, 7)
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
            for setting, mask in zip(SETTINGS, (~displaced, displaced)):
                keep = (category == cat) & mask
                part = {k: v[keep] for k, v in errors.items()}
                summary[cat][setting][name] = summarize_errors(part)
        rows.extend(_case_rows(name, cases, errors))
    return summary, rows


def _case_rows(method: str, cases: Sequence[DiagnosticCase], errors: Mapping) -> list[dict]:
    rows = []
    for i, case in enumerate(cases):
        rows.append(
            {
                "method": method,
                "category": case.obj.tracklet.category,
                "tracklet": case.obj.tracklet.id,
                "scene": case.obj.key[0],
                "frame": case.obj.key[1],
                "offset_index": case.offset_index,
                "points_in_box": case.obj.points,
                "range_m": float(np.hypot(*case.obj.box[:2])),
                **{k: float(v[i]) for k, v in errors.items()},
            }
        )
    return rows


def format_diagnostic_table(summary: Mapping[str, Mapping], title: str | None = None) -> str:
    """One row per class, start and method: objects, mean 3D IoU, BEV centre error and the
    errors along the box's length / width (mean |error| / signed bias), metres."""
    from mcstn.evaluation.results import order_categories
    from mcstn.evaluation.tables.render import aligned_lines as _render

    head = [
        [
            "Class",
            "Start",
            "Method",
            "Objects",
            "IoU 3D",
            "Centre err (m)",
            "Length err / bias (m)",
            "Width err / bias (m)",
            "Range bias (m)",
        ]
    ]
    body = []
    for cat in order_categories(summary):
        for setting in SETTINGS:
            for name, s in summary[cat][setting].items():
                if not s["objects"]:
                    continue
                body.append(
                    [
                        cat,
                        "true box" if setting == "zero_offset" else "displaced",
                        name,
                        str(s["objects"]),
                        f"{s['iou3d']:.3f}",
                        f"{s['centre_error_m']:.3f}",
                        f"{s['length_error_m']:.3f} / {s['length_bias_m']:+.3f}",
                        f"{s['width_error_m']:.3f} / {s['width_bias_m']:+.3f}",
                        f"{s['range_bias_m']:+.3f}",
                    ]
                )
    lines = [title] if title else []
    if not body:
        return "\n".join([*lines, "no labelled object with enough points in the chosen frames"])
    lines.extend(_render(head, body, align_left=3))
    return "\n".join(lines)


def write_case_rows(rows: Sequence[Mapping], path) -> None:
    """One CSV line per case and method (the rows of :func:`diagnose_dataset`)."""
    import csv

    fields = list(rows[0]) if rows else ["method", "category", "tracklet"]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
