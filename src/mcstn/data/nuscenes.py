"""nuScenes tracking (design §6), read straight from the dataset's JSON tables and LIDAR_TOP
``.pcd.bin`` files (float32 x 5: x, y, z, intensity, ring); the devkit is optional.

* A tracklet is one ``instance`` of a tracked class in one scene, on every LIDAR_TOP sweep from
  its first to its last annotated key frame. Between key frames the box is interpolated in the
  global frame by sweep timestamp: linear centre, shortest-arc slerp of the rotation, size of
  the earlier key frame. ``meta["scored"]`` marks the frames with a real annotation (key
  frames); the evaluator pools only those. ``key_frames_only`` keeps the key frames alone.
* Boxes are converted to the project's box type in the LIDAR_TOP sensor frame of each sweep:
  global -> ego (that sweep's ``ego_pose``) -> sensor (its ``calibrated_sensor``). nuScenes
  size is (w, l, h); rotations are quaternions (w, x, y, z). Units: metres, radians, µs.
* ``Tracklet.frames`` are indices into the scene's LIDAR_TOP sweep chain (first key frame = 0),
  also in key-frames-only mode (then with gaps).
* ``pedestrian`` = ``human.pedestrian.*`` without stroller, wheelchair and personal_mobility
  (the devkit's detection classes and the SOT codebases).
* ``view="front"`` keeps only the key-frame boxes that project into the CAM_FRONT image, as
  the devkit's KITTI export does (the paper's tracklet set, :mod:`.nuscenes_view`);
  ``"360"`` keeps every box. A tracklet then runs from its first to its last box in view.

Classes, splits and the table index: :mod:`.nuscenes_tables`; poses: :mod:`.nuscenes_poses`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from mcstn.data.nuscenes_poses import (  # noqa: F401 - re-exported (the reader's API)
    global_to_sensor,
    interpolate_pose,
    quat_conjugate,
    quat_from_yaw,
    quat_multiply,
    quat_to_matrix,
    quat_yaw,
    sensor_pose,
    slerp,
)
from mcstn.data.nuscenes_tables import (
    TABLES,
    NuScenesTables,
    load_table,
    locate_tables,
    resolve_categories,
    select_scenes,
)
from mcstn.data.nuscenes_view import CAMERA_CHANNEL, IMAGE_SIZE, VIEWS, in_front_view
from mcstn.data.scans import ScanCache, read_scan
from mcstn.data.tracklets import Tracklet, TrackletSummaries
from mcstn.errors import DataError


# ---------------------------------------------------------------------- dataset
class NuScenesTracking(TrackletSummaries):
    """Tracklets of one nuScenes split (scenes by name) and class(es), LIDAR_TOP sweeps.

    ``root``: dataset root holding ``<version>/`` tables and ``samples/``, ``sweeps/``.
    ``version``: table folder (None: by split, see
    :func:`~mcstn.data.nuscenes_tables.default_version`, or the only
    ``v1.0-*`` folder present). ``split``: a split name (from ``split_file`` or the devkit),
    ``"all"`` (every scene of the tables), or scene names (list or comma-separated).
    ``skip_empty_first``: drop tracklets whose first annotation has ``num_lidar_pts == 0``.
    ``missing``: "error" raises :class:`ScanError` for a missing scan, "flag" returns (0, 4)
    points and records the sample_data token in ``missing_frames``; with "error", a tree whose
    sweeps between key frames are absent is refused when opened (track key frames only).
    ``view``: "360" (every box) or "front" (CAM_FRONT image only, the paper's set).
    """

    name = "nuscenes"

    def __init__(
        self,
        root: str | Path,
        version: str | None = None,
        split: str | Sequence[str] = "val",
        category: str | Sequence[str] = "car",
        key_frames_only: bool = False,
        split_file: str | Path | None = None,
        skip_empty_first: bool = True,
        scan_cache_size: int = 8,
        missing: str = "error",
        max_tracklets: int | None = None,
        view: str = "360",
    ) -> None:
        if view not in VIEWS:
            raise DataError(f"unknown nuScenes view {view!r}: use one of {VIEWS}")
        self.view = view
        self.root = Path(root)
        self.split = split
        self.categories = resolve_categories(category)
        self.key_frames_only = bool(key_frames_only)
        self.skip_empty_first = bool(skip_empty_first)
        self.scan_cache_size = max(0, int(scan_cache_size))
        self.missing = missing
        self._scans = ScanCache(self.scan_cache_size, missing)
        self.missing_frames: set[str] = self._scans.missing  # sample_data tokens
        self.table_dir, self.data_root = locate_tables(self.root, version, split)
        self.version = self.table_dir.name
        self.skipped_empty: list[str] = []  # ids of tracklets dropped by skip_empty_first

        t = {name: load_table(self.table_dir, name) for name in TABLES}
        try:
            self.tables = NuScenesTables(t, self.table_dir)
            self.scenes = select_scenes(t["scene"], split, split_file, self.table_dir)
            self.tracklets: list[Tracklet] = []
            for scene in self.scenes:
                self.tracklets.extend(self._scene_tracklets(scene))
        except KeyError as exc:
            raise DataError(
                f"{self.table_dir}: a nuScenes record lacks the field or token {exc}"
            ) from None
        if max_tracklets is not None:
            self.tracklets = self.tracklets[: int(max_tracklets)]
        if missing == "error":
            self._check_sweeps()

    def _scene_tracklets(self, scene: dict) -> list[Tracklet]:
        chain, key_index = self.tables.sweep_chain(scene)
        per_instance: dict[str, list[tuple[int, dict]]] = {}
        for sample_token, i in key_index.items():
            for ann in self.tables.annotations_by_sample.get(sample_token, []):
                if self.tables.instance_class.get(ann["instance_token"]) not in self.categories:
                    continue
                if self.view == "front" and not self._in_front_view(ann, chain[i]):
                    continue
                per_instance.setdefault(ann["instance_token"], []).append((i, ann))
        tracklets = []
        order = sorted(per_instance.items(), key=lambda kv: (min(i for i, _ in kv[1]), kv[0]))
        for instance, anns in order:
            anns.sort(key=lambda ia: ia[0])
            track = self._make_tracklet(scene["name"], instance, anns, chain)
            if track is not None:
                tracklets.append(track)
        return tracklets

    def _make_tracklet(
        self, scene_name: str, instance: str, anns: list[tuple[int, dict]], chain: list[str]
    ) -> Tracklet | None:
        category = self.tables.instance_class[instance]
        if self.skip_empty_first and int(anns[0][1].get("num_lidar_pts", 1)) == 0:
            self.skipped_empty.append(f"{scene_name}-{instance}")
            return None
        frames, centers, sizes, quats, scored, ann_tokens, npts = [], [], [], [], [], [], []

        def add(i, c, s, q, ann):
            frames.append(i)
            centers.append(c)
            sizes.append(s)
            quats.append(q)
            scored.append(ann is not None)
            ann_tokens.append(None if ann is None else ann["token"])
            npts.append(-1 if ann is None else int(ann.get("num_lidar_pts", -1)))

        for k, (i0, a0) in enumerate(anns):
            c0, s0, q0 = a0["translation"], a0["size"], a0["rotation"]
            add(i0, c0, s0, q0, a0)
            if self.key_frames_only or k + 1 == len(anns):
                continue
            i1, a1 = anns[k + 1]
            t0 = self.tables.sample_data[chain[i0]]["timestamp"]
            t1 = self.tables.sample_data[chain[i1]]["timestamp"]
            for i in range(i0 + 1, i1):
                ti = self.tables.sample_data[chain[i]]["timestamp"]
                alpha = (ti - t0) / (t1 - t0) if t1 != t0 else 0.0
                c, q = interpolate_pose(c0, q0, a1["translation"], a1["rotation"], alpha)
                add(i, c, s0, q, None)  # size of the earlier key frame
        tokens = [chain[i] for i in frames]
        records = [self.tables.sample_data[tok] for tok in tokens]
        egos = [self.tables.ego_pose[sd["ego_pose_token"]] for sd in records]
        sensors = [self.tables.calibrated_sensor[sd["calibrated_sensor_token"]] for sd in records]
        boxes = global_to_sensor(
            np.asarray(centers, dtype=np.float64),
            np.asarray(sizes, dtype=np.float64),
            np.asarray(quats, dtype=np.float64),
            _stack_poses(egos),
            _stack_poses(sensors),
        )
        meta = {
            "scored": scored,
            "instance_token": instance,
            "sample_data_tokens": tokens,
            "timestamps": [int(self.tables.sample_data[tok]["timestamp"]) for tok in tokens],
            "annotation_tokens": ann_tokens,
            "num_lidar_pts": npts,
        }
        return Tracklet("nuscenes", scene_name, instance, category, frames, boxes, meta)

    def _in_front_view(self, ann: dict, lidar_token: str) -> bool:
        """Whether the key-frame box ``ann`` projects into its sample's CAM_FRONT image."""
        camera = self.tables.key_camera.get(ann["sample_token"])
        if camera is None:
            raise DataError(
                f"{self.table_dir}: sample {ann['sample_token']} has no {CAMERA_CHANNEL} key "
                "frame: the front view needs it (use data.nuscenes_view=360)"
            )
        lidar = self.tables.sample_data[lidar_token]
        lidar_cs = self.tables.calibrated_sensor[lidar["calibrated_sensor_token"]]
        camera_cs = self.tables.camera_calibration[camera["calibrated_sensor_token"]]
        box = global_to_sensor(
            ann["translation"],
            ann["size"],
            ann["rotation"],
            self.tables.ego_pose[lidar["ego_pose_token"]],
            lidar_cs,
        )[0]

        def pose(cs):
            return quat_to_matrix(np.asarray(cs["rotation"])), np.asarray(cs["translation"])

        size = (camera.get("width") or IMAGE_SIZE[0], camera.get("height") or IMAGE_SIZE[1])
        return in_front_view(
            box, pose(lidar_cs), pose(camera_cs), camera_cs["camera_intrinsic"], size
        )

    def _check_sweeps(self) -> None:
        """Refuse a download without ``sweeps/`` unless key frames only are tracked: the first
        interpolated sweep of the tracklets must be on disk."""
        for t in self.tracklets:
            between = [k for k, scored in enumerate(t.meta["scored"]) if not scored]
            if between:
                path = self.scan_path(t.meta["sample_data_tokens"][between[0]])
                if not path.is_file():
                    raise DataError(
                        f"{path}: the LIDAR_TOP sweeps between key frames are missing (a "
                        "download without sweeps/?); track key frames only with "
                        "--set data.key_frames_only=true"
                    )
                return

    # ------------------------------------------------------------------ scans
    def scan_path(self, sample_data_token: str) -> Path:
        """Path of the ``.pcd.bin`` of a LIDAR_TOP sample_data record."""
        return self.data_root / self.tables.sample_data[sample_data_token]["filename"]

    def load_sweep(self, sample_data_token: str) -> np.ndarray:
        """Points (N, 4) float32 (x, y, z, intensity) of one sweep in its sensor frame (m)."""
        return self._scans.get(
            sample_data_token, lambda: read_pcd_bin(self.scan_path(sample_data_token))
        )

    def load_points(self, tracklet: Tracklet, index: int) -> np.ndarray:
        """Points (N, 4) float32 of frame ``tracklet.frames[index]`` in its LIDAR_TOP frame."""
        return self.load_sweep(tracklet.meta["sample_data_tokens"][index])

    # ------------------------------------------------------------------ summaries
    def scan_pose(self, tracklet: Tracklet, index: int) -> np.ndarray:
        """(4, 4) the sensor pose of ``tracklet``'s ``index``-th sweep in the global frame (its
        ego pose and calibrated sensor; design §3.11)."""
        record = self.tables.sample_data[tracklet.meta["sample_data_tokens"][index]]
        return sensor_pose(
            self.tables.ego_pose[record["ego_pose_token"]],
            self.tables.calibrated_sensor[record["calibrated_sensor_token"]],
        )

    @property
    def num_scored_frames(self) -> int:
        return sum(int(t.scored.sum()) for t in self.tracklets)

    def stats(self) -> dict[str, dict[str, int]]:
        """``{category: {"tracklets", "frames", "scored_frames"}}``."""
        out = self.category_counts(
            self.categories, lambda t: {"scored_frames": int(t.scored.sum())}
        )
        for row in out.values():
            row.setdefault("scored_frames", 0)
        return out

    def __repr__(self) -> str:
        return (
            f"NuScenesTracking(root={str(self.root)!r}, version={self.version!r}, "
            f"scenes={len(self.scenes)}, categories={self.categories}, "
            f"tracklets={len(self.tracklets)}, key_frames_only={self.key_frames_only})"
        )


def _stack_poses(records: list[Mapping]) -> dict[str, np.ndarray]:
    """Per-frame pose records -> {"translation": (N, 3), "rotation": (N, 4)}."""
    return {
        key: np.array([r[key] for r in records], dtype=np.float64)
        for key in ("translation", "rotation")
    }


def read_pcd_bin(path: str | Path) -> np.ndarray:
    """A nuScenes ``.pcd.bin`` (float32 x 5: x, y, z, intensity, ring) as (N, 4) float32
    (x, y, z, intensity); rows with NaN/inf dropped. Raises :class:`ScanError`."""
    return read_scan(path, bin_columns=5)


__all__ = [
    "NuScenesTracking",
    "global_to_sensor",
    "interpolate_pose",
    "quat_conjugate",
    "quat_from_yaw",
    "quat_multiply",
    "quat_to_matrix",
    "quat_yaw",
    "read_pcd_bin",
    "slerp",
]
