"""Which part of the boxes costs the Success: an eval folder's frames, scored again with one
part of every predicted box replaced by the truth (height ``z``, ``yaw``, the centre's ``xy``),
and the median error of each part. A part whose column rises far above the Success holds
what is lost. Run (an ``mcstn eval`` output folder, or one seed's ``frames.csv``):

    python scripts/error_parts.py eval/pandaset_net/seed_0 eval/choose/net_s0/mined

``--by-length 3.8,4.2,4.6``: one row per band of the true boxes' length (metres) as well, with
its number of frames (design §1.1: the height error of a size-normalised network grows with
the box's length).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from mcstn.evaluation.metrics import success
from mcstn.geometry.iou import iou3d

FIELDS = ("x", "y", "z", "w", "l", "h", "yaw")
PARTS = {"z": [2], "yaw": [6], "xy": [0, 1]}  # box columns each part replaces


def read_frames(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(predicted, true) boxes (N, 7) of the frames.csv at ``path`` (or in the folder)."""
    path = path / "frames.csv" if path.is_dir() else path
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    predicted = np.array([[float(r[f"pred_{k}"]) for k in FIELDS] for r in rows])
    truth = np.array([[float(r[f"gt_{k}"]) for k in FIELDS] for r in rows])
    return predicted.reshape(-1, 7), truth.reshape(-1, 7)


def parts_table(predicted: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """Success as scored, with each part of :data:`PARTS` made right, and the median errors
    (metres; yaw in degrees, modulo 180)."""
    out = {"success": success(iou3d(predicted, truth))}
    for name, columns in PARTS.items():
        mended = predicted.copy()
        mended[:, columns] = truth[:, columns]
        out[f"{name} right"] = success(iou3d(mended, truth))
    out["|dz| m"] = float(np.median(np.abs(predicted[:, 2] - truth[:, 2])))
    out["dz m"] = float(np.median(predicted[:, 2] - truth[:, 2]))
    out["|dxy| m"] = float(np.median(np.hypot(*(predicted[:, :2] - truth[:, :2]).T)))
    turn = (predicted[:, 6] - truth[:, 6] + np.pi / 2) % np.pi - np.pi / 2
    out["|dyaw| deg"] = float(np.degrees(np.median(np.abs(turn))))
    return out


def length_bands(lengths: np.ndarray, edges: list[float]) -> list[tuple[str, np.ndarray]]:
    """(label, mask) of every band of ``lengths`` (N,) metres between consecutive ``edges``
    (increasing), the open ends included; empty bands left out."""
    bounds = [-np.inf, *edges, np.inf]
    bands = []
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        mask = (lengths >= lo) & (lengths < hi)
        label = (
            f"l < {hi:g}" if lo == -np.inf else f"l >= {lo:g}" if hi == np.inf else f"{lo:g}-{hi:g}"
        )
        if mask.any():
            bands.append((label + " m", mask))
    return bands


def cell(key: str, value: float) -> str:
    """A table cell: metres signed to the millimetre, the frame count whole, Success to 0.1."""
    if key.endswith(" m"):
        return f"{value:+.3f}"
    return f"{value:.0f}" if key == "n" else f"{value:.1f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--by-length", default=None, help="band edges, metres: 3.8,4.2,4.6")
    args = parser.parse_args(argv)
    edges = [float(e) for e in args.by_length.split(",")] if args.by_length else []
    header = None
    for folder in args.folders:
        predicted, truth = read_frames(folder)
        rows = [(str(folder), np.ones(len(truth), bool))]
        if edges:
            rows += [
                (f"{folder} {label}", mask) for label, mask in length_bands(truth[:, 4], edges)
            ]
        for name, mask in rows:
            row = {"n": float(mask.sum()), **parts_table(predicted[mask], truth[mask])}
            if header is None:
                header = list(row)
                print("| frames | " + " | ".join(header) + " |")
                print("|---|" + "---|" * len(header))
            cells = " | ".join(cell(k, row[k]) for k in header)
            print(f"| {name} | {cells} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
