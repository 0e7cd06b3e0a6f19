"""How well mined boxes match known ones (a simulated world's parked cars): greedy matching
by bird's-eye centre distance, precision, recall, centre and yaw errors. Boxes of both sets
are in one frame (scan 0's sensor frame, metres, radians)."""

from __future__ import annotations

import numpy as np

from mcstn.geometry.boxes import as_boxes, boxes_to_box_frame, center_distance


def yaw_error_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| in degrees modulo 180 (a still object's heading is known up to 180 degrees)."""
    d = (np.asarray(a) - np.asarray(b) + np.pi / 2) % np.pi - np.pi / 2
    return np.degrees(np.abs(d))


def match_objects(
    mined: np.ndarray,
    truth: np.ndarray,
    eligible: np.ndarray | None = None,
    radius: float = 1.0,
    sensor_path: np.ndarray | None = None,
) -> dict:
    """Match ``mined`` (K, 7) to ``truth`` (N, 7) boxes, nearest pairs first, centres within
    ``radius`` m in bird's-eye view. ``eligible`` (N,) marks the true boxes recall counts
    (e.g. those seen with enough points); a mined box matching any true box is a true
    positive. ``sensor_path`` (T, >=2): the sensor's positions (scan 0's frame, m); with it
    ``range_bias`` is the mean signed centre error towards the nearest of them (positive: the
    mined box sits nearer the side the sensor saw). Returns precision, recall, the mean and
    largest 3D centre error (m) and yaw error (degrees, modulo 180) over the matched eligible
    boxes, and the pairs."""
    mined = as_boxes(np.asarray(mined).reshape(-1, 7))
    truth = as_boxes(np.asarray(truth).reshape(-1, 7))
    eligible = np.ones(len(truth), bool) if eligible is None else np.asarray(eligible, bool)
    pairs: list[tuple[int, int]] = []
    if len(mined) and len(truth):
        d = np.hypot(*(mined[:, None, :2] - truth[None, :, :2]).transpose(2, 0, 1))
        used_m, used_t = set(), set()
        for flat in np.argsort(d, axis=None):
            i, j = divmod(int(flat), len(truth))
            if d[i, j] > radius:
                break
            if i in used_m or j in used_t:
                continue
            used_m.add(i)
            used_t.add(j)
            pairs.append((i, j))
    good = [(i, j) for i, j in pairs if eligible[j]]
    centre = np.array([float(center_distance(mined[i], truth[j])) for i, j in good])
    yaw = np.array([float(yaw_error_deg(mined[i, 6], truth[j, 6])) for i, j in good])
    # signed: the mined box's centre in the true box's frame (x along its length; the sign of
    # x and y is that of a heading known up to 180 degrees, so only z is kept) and its size
    # less the true size (w, l, h), metres
    bias = np.array(
        [
            [float(boxes_to_box_frame(mined[i], truth[j])[2]), *(mined[i, 3:6] - truth[j, 3:6])]
            for i, j in good
        ]  # fmt: skip
    ).reshape(-1, 4)
    toward = np.array(
        [_towards_path(mined[i, :2] - truth[j, :2], truth[j, :2], sensor_path) for i, j in good]
    ) if sensor_path is not None else np.zeros(0)  # fmt: skip
    return {
        "range_bias": float(toward.mean()) if len(toward) else float("nan"),
        "mined": len(mined),
        "true": int(eligible.sum()),
        "matched": len(pairs),
        "precision": len(pairs) / len(mined) if len(mined) else float("nan"),
        "recall": len(good) / int(eligible.sum()) if eligible.any() else float("nan"),
        "centre_error_mean": float(centre.mean()) if len(centre) else float("nan"),
        "centre_error_max": float(centre.max()) if len(centre) else float("nan"),
        "yaw_error_mean": float(yaw.mean()) if len(yaw) else float("nan"),
        "yaw_error_max": float(yaw.max()) if len(yaw) else float("nan"),
        # mean signed errors over the matched counted boxes: dz, dw, dl, dh (metres)
        "bias_z_w_l_h": [round(float(v), 3) for v in bias.mean(0)] if len(bias) else [],
        "pairs": pairs,
    }


def _towards_path(error: np.ndarray, centre: np.ndarray, path: np.ndarray) -> float:
    """``error`` (2,) m projected on the unit vector from ``centre`` (2,) to the nearest
    point of ``path`` (T, >=2)."""
    path = np.asarray(path)[:, :2]
    near = path[np.argmin(np.hypot(*(path - centre).T))]
    direction = (near - centre) / max(float(np.hypot(*(near - centre))), 1e-9)
    return float(error @ direction)


def visible_counts(boxes: np.ndarray, poses: np.ndarray, scans) -> np.ndarray:
    """Points (N, T) each box of scan 0's frame (N, 7) holds in each scan (``scans``: T
    arrays (M, >=3) in their own sensor frames, or callables returning them), the box carried
    into the scan by the inverse of ``poses`` (T, 4, 4)."""
    from mcstn.geometry.boxes import points_in_box
    from mcstn.mining.mine import box_in_scan

    boxes = as_boxes(np.asarray(boxes).reshape(-1, 7))
    counts = np.zeros((len(boxes), len(poses)), dtype=np.int64)
    for t, scan in enumerate(scans):
        pts = np.asarray(scan() if callable(scan) else scan)[:, :3]
        pts = pts[np.argsort(pts[:, 0], kind="stable")]
        for k, box in enumerate(boxes):
            local = box_in_scan(box, poses[t])
            reach = float(np.hypot(local[3], local[4]))
            lo, hi = np.searchsorted(pts[:, 0], [local[0] - reach, local[0] + reach])
            near = pts[lo:hi]
            near = near[np.abs(near[:, 1] - local[1]) < reach]
            counts[k, t] = int(points_in_box(near, local).sum()) if len(near) else 0
    return counts
