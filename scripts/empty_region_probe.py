"""Where a network puts a car when its search region is empty (design §4.10).

A search region with fewer than 3 points reaches the network as all-zero points (as the
tracker sends it, ``geometry/crops.py: sample_points``). Nothing in it says where the car is,
so the best answer is the search centre: offset 0. This prints the offset each checkpoint
decodes there (metres, the search region's box frame) and its score, with a dense template (a
3.9 x 1.6 x 1.5 m box filled uniformly) and with an all-zero one. A network that answers a
step of 0.4 m from nothing walks 0.4 m a scan away from an unseen car. Run:

    python scripts/empty_region_probe.py synthetic-car runs/sparse44b/best.pt
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch

from mcstn.model import decode_peak
from mcstn.model.checkpoints import load_network

CAR = (1.6, 3.9, 1.5)  # w, l, h (m): the size normalisation's reference length (§1.1)


def probe(model, model_cfg, template: np.ndarray) -> tuple[np.ndarray, float]:
    """(offset (4,): dx, dy, dz m and dyaw rad, score) for an all-zero search region."""
    search = torch.zeros((1, model_cfg.search_points, 3))
    with torch.inference_mode():
        peak = model.forward_peak(torch.from_numpy(template[None]), search)
    peak = {k: v.float() if v.is_floating_point() else v for k, v in peak.items()}
    sizes = torch.tensor([CAR], dtype=torch.float64)
    offsets, scores = decode_peak(peak, model_cfg, None, sizes)
    return offsets[0].double().numpy(), float(scores[0])


def templates(count: int, seed: int = 0) -> dict[str, np.ndarray]:
    """A dense car-sized template (points uniform in the box, box frame) and an empty one."""
    rng = np.random.default_rng(seed)
    w, length, h = CAR
    half = np.array([length, w, h]) / 2
    dense = rng.uniform(-half, half, (count, 3)).astype(np.float32)
    return {"dense template": dense, "empty template": np.zeros((count, 3), np.float32)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+", help="paths or shipped names")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    print("| checkpoint | template | dx, dy (m) | step (m) | score |")
    print("|---|---|---|---|---|")
    for source in args.checkpoints:
        model, cfg = load_network(source)
        for name, template in templates(cfg.model.template_points).items():
            offset, score = probe(model, cfg.model, template)
            step = float(np.hypot(*offset[:2]))
            shift = f"{offset[0]:+.2f}, {offset[1]:+.2f}"
            print(f"| {source} | {name} | {shift} | {step:.2f} | {score:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
