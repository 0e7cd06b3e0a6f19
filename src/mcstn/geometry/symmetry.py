"""The two symmetries of one tracking step in a box's canonical frame (design §1.2).

Turning a whole step (template crops, search region and the answer) half a turn about the
box's vertical axis, ``(x, y) -> (-x, -y)``, or mirroring it, ``y -> -y``, gives another valid
step: the network's answer should turn with it. Each view is its own inverse and the two
commute, so a view named by (half_turn, mirror) maps points and offsets there and back alike.
"""

from __future__ import annotations

import numpy as np

# the four views of the group, (half_turn, mirror); the first is the step itself
VIEWS: dict[str, tuple[bool, bool]] = {
    "identity": (False, False),
    "half_turn": (True, False),
    "mirror": (False, True),
    "half_turn_mirror": (True, True),
}


def view_points(points: np.ndarray, half_turn: bool, mirror: bool) -> np.ndarray:
    """(..., >=3) canonical-frame points (metres) seen in the view; a copy when it moves them,
    the input itself for the identity."""
    if not (half_turn or mirror):
        return points
    out = np.array(points, copy=True)
    if half_turn:
        out[..., 0] = -out[..., 0]
        out[..., 1] = -out[..., 1]
    if mirror:
        out[..., 1] = -out[..., 1]
    return out


def view_offsets(offsets: np.ndarray, half_turn: bool, mirror: bool) -> np.ndarray:
    """(..., 4) offsets or targets (dx, dy, dz m, dyaw rad; canonical frame) seen in the view:
    the centre moves as a point (the half turn negates dx and dy, the mirror dy), and the
    mirror also negates dyaw."""
    out = view_points(offsets, half_turn, mirror)
    if mirror:
        out[..., 3] = -out[..., 3]  # a copy: view_points copies whenever a view moves points
    return out
