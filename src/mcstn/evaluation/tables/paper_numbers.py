"""The paper's own numbers (design §8 and the paper's tables), for side-by-side comparison.

Success / Precision are 0-100 as printed in the paper (one decimal). Frame counts are the
paper's "number of frames for test" of each column. Ablation numbers are KITTI Car, test split
(the paper: "all ablation studies are conducted on the car class of the KITTI dataset"); they
are keyed by the variant names of :mod:`mcstn.experiments.ablation`.
"""

from __future__ import annotations

METHOD = "MCSTN (paper)"

# Table I: KITTI (test split, scenes 19-20), "Ours" row.
KITTI = {
    "Car": (73.6, 84.7),
    "Pedestrian": (56.8, 83.7),
    "Van": (62.6, 74.4),
    "Cyclist": (41.4, 54.6),
    "Mean": (64.6, 82.7),
}
KITTI_FRAMES = {"Car": 6424, "Pedestrian": 6088, "Van": 1248, "Cyclist": 308, "Mean": 14068}

# Table II: nuScenes (150 val scenes, KITTI-trained models), "Ours" row.
NUSCENES = {
    "car": (32.5, 36.2),
    "pedestrian": (19.4, 28.3),
    "truck": (22.6, 18.0),
    "bicycle": (20.4, 19.8),
    "Mean": (27.2, 31.2),
}
NUSCENES_FRAMES = {"car": 15578, "pedestrian": 8019, "truck": 3710, "bicycle": 501, "Mean": 27808}

# Table III: Waymo LiDAR-SOT (KITTI-trained models), "ours" rows, per class and difficulty.
WAYMO_LEVELS = ("Easy", "Medium", "Hard", "Mean")
WAYMO = {
    "vehicle": {
        "Easy": (68.6, 73.8),
        "Medium": (59.3, 67.6),
        "Hard": (55.1, 65.3),
        "Mean": (61.4, 69.2),
    },
    "pedestrian": {
        "Easy": (30.3, 48.2),
        "Medium": (25.4, 39.3),
        "Hard": (23.5, 36.2),
        "Mean": (26.5, 41.5),
    },
}
WAYMO_FRAMES = {
    "vehicle": {"Easy": 67832, "Medium": 61252, "Hard": 56647, "Mean": 185731},
    "pedestrian": {"Easy": 85280, "Medium": 82253, "Hard": 74219, "Mean": 241752},
}

SPEED_FPS = 25.0  # on one RTX 2080 Ti

# Tables IV-VIII: ablations on KITTI Car (test), keyed by study and variant name.
ABLATIONS: dict[str, dict[str, tuple[float, float]]] = {
    "stages": {  # Table IV
        "stages_1": (72.0, 83.5),
        "stages_2": (73.6, 84.7),
        "stages_3": (72.1, 83.7),
        "stages_4": (72.9, 84.2),
    },
    "alpha": {  # Table V
        "alpha_0": (72.5, 83.7),
        "alpha_0.1": (73.6, 84.7),
        "alpha_0.2": (71.3, 83.2),
        "alpha_0.3": (72.5, 84.0),
    },
    "correlation": {  # Table VI (no deep supervision in either column)
        "single_s2": (70.6, 81.7),
        "multi_s2": (72.5, 83.7),
        "single_s3": (71.3, 82.4),
        "multi_s3": (71.8, 83.3),
        "single_s4": (71.6, 82.4),
        "multi_s4": (72.1, 84.0),
    },
    "fusion": {  # Table VII
        "one_way_s2": (73.6, 84.7),
        "two_way_s2": (72.4, 83.8),
        "one_way_s3": (72.1, 83.7),
        "two_way_s3": (71.9, 83.1),
        "one_way_s4": (72.9, 84.2),
        "two_way_s4": (71.5, 82.6),
    },
    "dense": {  # Table VIII
        "dense_none": (71.4, 82.8),
        "dense_stages": (72.5, 83.4),
        "dense_stages_localization": (73.6, 84.7),
    },
}

ABLATION_TABLES = {
    "stages": "Table IV (number of stages)",
    "alpha": "Table V (deep-supervision weight)",
    "correlation": "Table VI (single vs multi-correlation)",
    "fusion": "Table VII (one- vs two-way fusion)",
    "dense": "Table VIII (dense connection)",
}


def dataset_numbers(dataset: str) -> tuple[dict, dict]:
    """(numbers, frames) of the paper's table for ``dataset`` (kitti / nuscenes / waymo)."""
    tables = {
        "kitti": (KITTI, KITTI_FRAMES),
        "nuscenes": (NUSCENES, NUSCENES_FRAMES),
        "waymo": (WAYMO, WAYMO_FRAMES),
    }
    if dataset not in tables:
        raise KeyError(f"the paper has no table for dataset {dataset!r}")
    return tables[dataset]


__all__ = [
    "ABLATIONS",
    "ABLATION_TABLES",
    "KITTI",
    "KITTI_FRAMES",
    "METHOD",
    "NUSCENES",
    "NUSCENES_FRAMES",
    "SPEED_FPS",
    "WAYMO",
    "WAYMO_FRAMES",
    "WAYMO_LEVELS",
    "dataset_numbers",
]
