"""KITTI calibration files and the label <-> box conversion.

Frames: *velodyne* (sensor frame of every box: x forward, y left, z up) and *rect* (rectified
camera 0: x right, y down, z forward). The full chain is ``p_rect = R_rect @ Tr_velo_cam @ p``;
``legacy=True`` leaves ``R_rect`` out, as older public 3D SOT code does. Units: metres, radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mcstn.data.files import read_text
from mcstn.errors import CalibrationError
from mcstn.geometry.boxes import as_boxes, normalize_angle

# canonical key -> (tracking spelling, object spelling, number of values)
_KEYS = {
    "P0": ("P0", "P0", 12),
    "P1": ("P1", "P1", 12),
    "P2": ("P2", "P2", 12),
    "P3": ("P3", "P3", 12),
    "R_rect": ("R_rect", "R0_rect", 9),
    "Tr_velo_cam": ("Tr_velo_cam", "Tr_velo_to_cam", 12),
    "Tr_imu_velo": ("Tr_imu_velo", "Tr_imu_to_velo", 12),
}
_ALIASES = {alias: key for key, (a, b, _) in _KEYS.items() for alias in (a, b)}


def _homogeneous(mat: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[: mat.shape[0], : mat.shape[1]] = mat
    return out


@dataclass
class KittiCalibration:
    """One KITTI calibration: projections ``P`` (3, 4) of cameras 0-3 (pixels, rect frame),
    ``R_rect`` (3, 3), ``Tr_velo_cam`` (3, 4) velodyne -> camera 0 and ``Tr_imu_velo`` (3, 4)
    IMU -> velodyne (metres)."""

    P: dict[str, np.ndarray]
    R_rect: np.ndarray
    Tr_velo_cam: np.ndarray
    Tr_imu_velo: np.ndarray = field(default_factory=lambda: np.eye(3, 4))
    source: str = field(default="<memory>", compare=False)

    def __post_init__(self) -> None:
        self.P = {k: np.asarray(v, dtype=np.float64).reshape(3, 4) for k, v in self.P.items()}
        self.R_rect = np.asarray(self.R_rect, dtype=np.float64).reshape(3, 3)
        self.Tr_velo_cam = np.asarray(self.Tr_velo_cam, dtype=np.float64).reshape(3, 4)
        self.Tr_imu_velo = np.asarray(self.Tr_imu_velo, dtype=np.float64).reshape(3, 4)
        self._check()

    # ------------------------------------------------------------------ validation
    def _check(self) -> None:
        mats = {"R_rect": self.R_rect, "Tr_velo_cam": self.Tr_velo_cam}
        mats.update({"Tr_imu_velo": self.Tr_imu_velo}, **self.P)
        for name, mat in mats.items():
            if not np.all(np.isfinite(mat)):
                raise CalibrationError(f"{self.source}: {name} holds non-finite values")
        for name, mat in (
            ("R_rect", self.R_rect),
            ("Tr_velo_cam", self.Tr_velo_cam[:, :3]),
            ("Tr_imu_velo", self.Tr_imu_velo[:, :3]),
        ):
            det = float(np.linalg.det(mat))
            if not np.isfinite(det) or abs(det) < 1e-6:
                raise CalibrationError(
                    f"{self.source}: {name} is not invertible (det of its 3x3 part = {det:.3g})"
                )

    # ------------------------------------------------------------------ I/O
    @classmethod
    def read(cls, path: str | Path) -> KittiCalibration:
        """Read a KITTI tracking (``R_rect``, ``Tr_velo_cam``, ``Tr_imu_velo``) or object
        (``R0_rect:``, ``Tr_velo_to_cam:``, ``Tr_imu_to_velo:``) calibration file."""
        path = Path(path)
        text = read_text(path, CalibrationError, "calibration file")
        values: dict[str, np.ndarray] = {}
        for lineno, line in enumerate(text.splitlines(), 1):
            tokens = line.split()
            if not tokens:
                continue
            name = tokens[0].rstrip(":")
            key = _ALIASES.get(name)
            if key is None:
                continue  # unknown keys (e.g. extra cameras) are ignored
            if key in values:
                raise CalibrationError(f"{path}:{lineno}: key {name} appears twice")
            count = _KEYS[key][2]
            if len(tokens) - 1 != count:
                raise CalibrationError(
                    f"{path}:{lineno}: key {name} needs {count} values, got {len(tokens) - 1}"
                )
            try:
                arr = np.array([float(t) for t in tokens[1:]], dtype=np.float64)
            except ValueError:
                raise CalibrationError(
                    f"{path}:{lineno}: key {name} has non-numeric values"
                ) from None
            if not np.all(np.isfinite(arr)):
                raise CalibrationError(f"{path}:{lineno}: key {name} has non-finite values")
            values[key] = arr
        missing = [_KEYS[k][0] + "/" + _KEYS[k][1] for k in _KEYS if k not in values]
        if missing:
            raise CalibrationError(f"{path}: missing key(s) {', '.join(missing)}")
        return cls(
            P={f"P{i}": values[f"P{i}"].reshape(3, 4) for i in range(4)},
            R_rect=values["R_rect"].reshape(3, 3),
            Tr_velo_cam=values["Tr_velo_cam"].reshape(3, 4),
            Tr_imu_velo=values["Tr_imu_velo"].reshape(3, 4),
            source=str(path),
        )

    def write(self, path: str | Path, spelling: str = "tracking") -> None:
        """Write the file in the ``"tracking"`` (as seq 0000) or ``"object"`` spelling; values
        carry 17 significant digits so that :meth:`read` gives back the same doubles."""
        if spelling not in ("tracking", "object"):
            raise CalibrationError(f"spelling must be 'tracking' or 'object', got {spelling!r}")
        col = 0 if spelling == "tracking" else 1
        mats = {f"P{i}": self.P[f"P{i}"] for i in range(4)}
        mats.update(R_rect=self.R_rect, Tr_velo_cam=self.Tr_velo_cam, Tr_imu_velo=self.Tr_imu_velo)
        lines = []
        for key, mat in mats.items():
            name = _KEYS[key][col]
            sep = ":" if (spelling == "object" or key.startswith("P")) else ""
            lines.append(f"{name}{sep} " + " ".join(f"{v:.16e}" for v in mat.ravel()))
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("\n".join(lines) + "\n")

    @classmethod
    def default(cls) -> KittiCalibration:
        """The calibration of KITTI tracking sequence 0000 (for simulators and tests)."""
        return cls(
            P={
                "P0": [721.5377, 0, 609.5593, 0, 0, 721.5377, 172.854, 0, 0, 0, 1, 0],
                "P1": [721.5377, 0, 609.5593, -387.5744, 0, 721.5377, 172.854, 0, 0, 0, 1, 0],
                "P2": [721.5377, 0, 609.5593, 44.85728, 0, 721.5377, 172.854, 0.2163791]
                + [0, 0, 1, 0.002745884],
                "P3": [721.5377, 0, 609.5593, -339.5242, 0, 721.5377, 172.854, 2.199936]
                + [0, 0, 1, 0.002729905],
            },
            R_rect=[
                [0.9999239, 0.00983776, -0.007445048],
                [-0.009869795, 0.9999421, -0.004278459],
                [0.007402527, 0.004351614, 0.9999631],
            ],
            Tr_velo_cam=[
                [0.007533745, -0.9999714, -0.000616602, -0.004069766],
                [0.01480249, 0.0007280733, -0.9998902, -0.07631618],
                [0.9998621, 0.00752379, 0.01480755, -0.2717806],
            ],
            Tr_imu_velo=[
                [0.9999976, 0.0007553071, -0.002035826, -0.8086759],
                [-0.0007854027, 0.9998898, -0.01482298, 0.3195559],
                [0.002024406, 0.01482454, 0.9998881, -0.7997231],
            ],
            source="<default: KITTI tracking 0000>",
        )

    # ------------------------------------------------------------------ transforms
    def velo_to_rect_matrix(self, legacy: bool = False) -> np.ndarray:
        """4x4 homogeneous transform velodyne -> rect camera (``R_rect`` left out if legacy)."""
        tr = _homogeneous(self.Tr_velo_cam)
        return tr if legacy else _homogeneous(self.R_rect) @ tr

    def rect_to_velo_matrix(self, legacy: bool = False) -> np.ndarray:
        """4x4 inverse of :meth:`velo_to_rect_matrix`."""
        return np.linalg.inv(self.velo_to_rect_matrix(legacy))

    def velo_to_rect(self, points: np.ndarray, legacy: bool = False) -> np.ndarray:
        """Points (N, >=3) velodyne frame -> (N, 3) rect camera frame (metres)."""
        return _apply(self.velo_to_rect_matrix(legacy), points)

    def rect_to_velo(self, points: np.ndarray, legacy: bool = False) -> np.ndarray:
        """Points (N, >=3) rect camera frame -> (N, 3) velodyne frame (metres)."""
        return _apply(self.rect_to_velo_matrix(legacy), points)

    def labels_to_boxes(
        self,
        locations: np.ndarray,
        dimensions: np.ndarray,
        rotation_y: np.ndarray,
        legacy: bool = False,
    ) -> np.ndarray:
        """KITTI label geometry -> boxes (N, 7) in the velodyne frame.

        ``locations`` (N, 3): rect camera frame, bottom centre (m); ``dimensions`` (N, 3) as
        (h, w, l) (m); ``rotation_y`` (N,) about camera y (rad). The box yaw is the direction
        of the heading vector (cos ry, 0, -sin ry) taken to the velodyne frame and projected on
        its ground plane (≈ -ry - pi/2), normalised to [-pi, pi).
        """
        loc = np.asarray(locations, dtype=np.float64).reshape(-1, 3)
        dims = np.asarray(dimensions, dtype=np.float64).reshape(-1, 3)
        ry = np.asarray(rotation_y, dtype=np.float64).reshape(-1)
        if not (len(loc) == len(dims) == len(ry)):
            raise ValueError("locations, dimensions and rotation_y must have the same length")
        h, w, l = dims[:, 0], dims[:, 1], dims[:, 2]
        centre_rect = loc.copy()
        centre_rect[:, 1] -= h / 2.0  # camera y points down
        inv = self.rect_to_velo_matrix(legacy)
        centre = _apply(inv, centre_rect)
        heading_cam = np.stack([np.cos(ry), np.zeros_like(ry), -np.sin(ry)], -1)
        heading = heading_cam @ inv[:3, :3].T
        yaw = normalize_angle(np.arctan2(heading[:, 1], heading[:, 0]))
        return np.concatenate([centre, np.stack([w, l, h, yaw], -1)], -1)

    def boxes_to_labels(
        self, boxes: np.ndarray, legacy: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact inverse of :meth:`labels_to_boxes`: boxes (N, 7) velodyne frame ->
        (locations (N, 3) rect bottom centre, dimensions (N, 3) (h, w, l), rotation_y (N,))."""
        boxes = as_boxes(boxes).reshape(-1, 7)
        w, l, h, yaw = boxes[:, 3], boxes[:, 4], boxes[:, 5], boxes[:, 6]
        loc = self.velo_to_rect(boxes[:, :3], legacy)
        loc[:, 1] += h / 2.0
        inv = self.rect_to_velo_matrix(legacy)[:3, :3]
        # heading_velo_xy = A @ (cos ry, -sin ry), A = rows x, y / columns x, z of inv
        a = inv[np.ix_([0, 1], [0, 2])]
        u = np.stack([np.cos(yaw), np.sin(yaw)], -1) @ np.linalg.inv(a).T
        ry = normalize_angle(np.arctan2(-u[:, 1], u[:, 0]))
        return loc, np.stack([h, w, l], -1), ry


def _apply(mat: np.ndarray, points: np.ndarray) -> np.ndarray:
    xyz = np.asarray(points, dtype=np.float64).reshape(-1, np.shape(points)[-1])[:, :3]
    return xyz @ mat[:3, :3].T + mat[:3, 3]
