"""Helpers shared by the tracking tests: comparing the runs of two ways to track."""

import numpy as np


def assert_same_boxes(runs, other_runs, atol: float = 1e-4) -> None:
    """Every run of ``runs`` has the boxes of the run of ``other_runs`` with its tracklet."""
    by_id = {run.tracklet.id: run for run in other_runs}
    for run in runs:
        np.testing.assert_allclose(
            np.stack(run.boxes), np.stack(by_id[run.tracklet.id].boxes), atol=atol
        )
