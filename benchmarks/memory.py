"""Peak memory of a long evaluation: tracks every tracklet of a KITTI-format tree (e.g. a
synthetic world from ``mcstn synth``) in subprocesses over growing frame budgets and prints
the peak RSS of each, to show memory stays bounded as the number of frames grows.

    python benchmarks/memory.py --root data/synthetic_train --split 0-15 --category all
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = """
import json, resource, sys, time
import torch
from mcstn.data.kitti import KittiTracking
from mcstn.evaluation.runner import evaluate_tracking
from mcstn.model.checkpoints import load_network

root, split, category, budget, model_name = sys.argv[1:6]
torch.set_num_threads(int(sys.argv[6]))
dataset = KittiTracking(root, split=split, category=category)
tracklets, frames = [], 0
for t in dataset.tracklets:
    if frames >= int(budget):
        break
    tracklets.append(t)
    frames += len(t)
model, cfg = load_network(model_name)
start = time.perf_counter()
result = evaluate_tracking(model, dataset, cfg, tracklets=tracklets, progress=False)
print(json.dumps({
    "frames": result.num_frames(),
    "scans": len({(t.scene, f) for t in tracklets for f in t.frames}),
    "seconds": time.perf_counter() - start,
    "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
}))
"""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--root", required=True)
    parser.add_argument("--split", default="all")
    parser.add_argument("--category", default="all")
    parser.add_argument("--model", default="synthetic-car")
    parser.add_argument("--budgets", default="1000,4000,12000", help="frames per run")
    parser.add_argument("--threads", default="2", help="torch threads of each run")
    args = parser.parse_args(argv)
    rows = []
    for budget in args.budgets.split(","):
        out = subprocess.run(
            [
                sys.executable,
                "-c",
                CHILD,
                args.root,
                args.split,
                args.category,
                budget,
                args.model,
                args.threads,
            ],  # fmt: skip
            capture_output=True,
            text=True,
            check=True,
        )
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
        r = rows[-1]
        print(
            f"{r['frames']:>7} tracked frames over {r['scans']:>5} scans: "
            f"peak RSS {r['peak_rss_mb']:.0f} MB, {r['seconds']:.0f} s",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
