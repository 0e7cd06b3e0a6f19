"""Page faults and kernel time per frame, with and without ``mcstn.runtime.retain_freed_memory``.

``python benchmarks/page_faults.py`` runs each workload in a fresh process twice: once as the
command line runs it (freed memory retained) and once with ``MCSTN_RETAIN_FREED_MEMORY=0``
(glibc's defaults). It prints the minor page faults and the system (kernel) CPU time per
frame or sample, which, unlike wall time, do not move with the machine's drift. Workloads:
``b1`` the dense forward at batch 1, ``b64`` ``forward_peak`` at batch 64 (per frame),
``train`` one Adam step at batch 32 (per sample).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys


def measure(workload: str, threads: int | None) -> str:
    """Run ``workload`` in this process; → one report line."""
    import torch

    from mcstn.config import ExperimentConfig
    from mcstn.model import MCSTN, MCSTNLoss, encode_targets
    from mcstn.model.flops import example_inputs
    from mcstn.runtime import retain_freed_memory

    applied = retain_freed_memory()
    if threads:
        torch.set_num_threads(threads)
    cfg = ExperimentConfig()
    torch.manual_seed(0)
    if workload == "train":
        model = MCSTN(cfg.model).train()
        loss_fn = MCSTNLoss(cfg.model)
        optimizer = torch.optim.Adam(model.parameters(), lr=cfg.train.lr)
        batch, calls = 32, 3
        template, search = example_inputs(cfg.model, batch)
        gt = torch.zeros(batch, 4)
        size = torch.tensor([[1.6, 3.9, 1.5]]).repeat(batch, 1)
        targets = encode_targets(gt, size, cfg.model)

        def call():
            loss, _ = loss_fn(model(template, search), targets)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()

    else:
        model = MCSTN(cfg.model).eval()
        batch, calls = (1, 50) if workload == "b1" else (64, 3)
        template, search = example_inputs(cfg.model, batch)
        forward = model if workload == "b1" else model.forward_peak

        def call():
            with torch.inference_mode():
                forward(template, search)

    for _ in range(3):  # warm-up: caches, allocator layout
        call()
    before = resource.getrusage(resource.RUSAGE_SELF)
    for _ in range(calls):
        call()
    after = resource.getrusage(resource.RUSAGE_SELF)
    per = calls * batch
    faults = (after.ru_minflt - before.ru_minflt) / per
    system_ms = 1000 * (after.ru_stime - before.ru_stime) / per
    user_ms = 1000 * (after.ru_utime - before.ru_utime) / per
    mode = "retained" if applied else "defaults"
    return (
        f"{workload:5s} {mode:8s}  {faults:7.0f} faults  {system_ms:6.2f} ms system  "
        f"{user_ms:7.2f} ms user CPU per {'sample' if workload == 'train' else 'frame'}"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workloads", default="b1,b64,train")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(measure(args.child, args.threads))
        return 0
    for workload in args.workloads.split(","):
        for retain in ("1", "0"):
            env = {**os.environ, "MCSTN_RETAIN_FREED_MEMORY": retain}
            command = [sys.executable, __file__, "--child", workload]
            if args.threads:
                command += ["--threads", str(args.threads)]
            out = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
            print(out.stdout.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
