"""What the test-time methods beside the network cost a tracking step after init.

One process, interleaved: the shipped ``synthetic-car`` tracker with its test-time defaults
against the same tracker without the height prior (design §3.9,
``tracker.height_prior.enabled=false``), then also without refinement by the first scan's
points (design §3.7, ``tracker.refinement.enabled=false``), then also without registration
beside the network (design §3.6, ``tracker.registration.enabled=false``), then the network
alone (``tracker.network_only=true``: calibration off too), and the defaults with the four
symmetric views (design §3.10, ``tracker.views.enabled=true``), single-object ``Tracker``
steps on real scans (PandaSet Car tracklets of ``../shared/data/pandaset_kitti``, held in
memory). The variants take turns tracklet by tracklet (the order reversed every other
tracklet and round), so a slow spell of a shared machine falls on all of them alike. Prints,
with the CPU, the median over rounds of each variant's milliseconds per step in wall time and
in CPU time (``time.process_time``), and the ratios to the shipped defaults. Earlier releases:
``benchmarks/compare_releases.py``.

Run: ``python benchmarks/test_time_methods.py [--root DIR] [--tracklets 10] [--rounds 3]
[--threads 1]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from dataclasses import replace
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from timing import tracking_round  # noqa: E402
from workload import PANDASET, real_car_tracklets  # noqa: E402

from mcstn.hardware import cpu_info  # noqa: E402
from mcstn.tracking import Tracker  # noqa: E402


def switched_off(tracker, *stages: str):
    """``tracker`` (a TrackerConfig) with the sections ``stages`` disabled."""
    return replace(
        tracker, **{name: replace(getattr(tracker, name), enabled=False) for name in stages}
    )


def tracker_variants(defaults) -> dict:
    """The tracker settings timed, by name: the shipped defaults first."""
    return {
        "shipped defaults": defaults,
        "without height prior": switched_off(defaults, "height_prior"),
        "without prior, refinement": switched_off(defaults, "height_prior", "refinement"),
        "without prior, refinement, registration": switched_off(
            defaults, "height_prior", "refinement", "registration"
        ),
        "network alone": replace(defaults, network_only=True),
        # the symmetric views (design §3.10, off by default): the defaults with all four
        "shipped defaults + four views": replace(
            defaults, views=replace(defaults.views, enabled=True)
        ),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default=str(PANDASET))
    parser.add_argument("--tracklets", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    tracklets, scans = real_car_tracklets(args.root, args.tracklets)
    shipped = Tracker.from_pretrained("synthetic-car")
    trackers = {
        name: Tracker(shipped.model, shipped.config, tracker_config=config)
        for name, config in tracker_variants(shipped.tracker_config).items()
    }
    times: dict[str, list[tuple]] = {name: [] for name in trackers}
    for round_index in range(args.rounds):
        milliseconds = tracking_round(trackers, tracklets, scans, round_index % 2 == 1)
        for name, value in milliseconds.items():
            times[name].append(value)
    frames = sum(len(scans[t.id]) - 1 for t in tracklets)
    print(
        f"{cpu_info().describe()}; {args.threads} thread(s); {len(tracklets)} tracklets, "
        f"{frames} steps per round, {args.rounds} rounds; ms/step wall / CPU"
    )
    medians = {
        name: [statistics.median(v[i] for v in values) for i in (0, 1)]
        for name, values in times.items()
    }
    wall0, cpu0 = medians["shipped defaults"]
    for name, values in times.items():
        wall, cpu = medians[name]
        rounds = ", ".join(f"{w:.1f}/{c:.1f}" for w, c in values)
        print(
            f"{name:40s} {wall:6.1f} / {cpu:5.1f} ms/step, {wall / wall0:.3f} / "
            f"{cpu / cpu0:.3f} x shipped (rounds: {rounds})"
        )


if __name__ == "__main__":
    main()
