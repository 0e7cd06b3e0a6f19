"""The tracker section of configs stored by earlier releases (checkpoints, weights files), in
today's layout.

Until the test-time pipeline (design §3.2) the tracker section was flat, with "off" spelled
per key (``false``, ``0``, a negative ``climb_step_m``, ``on_no_points: network``). A user's
YAML file or ``--set`` with such a key is an error that names the new key
(:data:`mcstn.config.schema.RENAMED_TRACKER_KEYS`); a file the package wrote itself is read
as it was meant, through :func:`upgrade_tracker_section`.
"""

from __future__ import annotations

import warnings
from typing import Any

# flat key -> (section, field) moved as they are
_MOVED = {
    "calibration_starts": ("calibration", "starts"),
    "calibration_spread": ("calibration", "spread"),
    "calibration_min_points": ("calibration", "min_points"),
    "lost_score": ("lost", "min_score"),
    "max_deviation_m": ("lost", "max_deviation_m"),
    "registration_still_m": ("registration", "still_m"),
    "registration_fit_margin": ("registration", "fit_margin"),
    "adaptation_pairs": ("adaptation", "pairs"),
    "adaptation_lr": ("adaptation", "lr"),
    "adaptation_layers": ("adaptation", "layers"),
    "refinement_fit_margin": ("refinement", "fit_margin"),
    "refinement_max_shift_m": ("refinement", "max_shift_m"),
    "refinement_clearance_m": ("refinement", "clearance_m"),
    "climb_grade": ("height_prior", "grade"),
}


def _is_flat(tracker: dict[str, Any]) -> bool:
    return isinstance(tracker.get("calibration"), bool) or any(
        key in tracker for key in (*_MOVED, "on_no_points", "climb_step_m", "adaptation_steps")
    )


def upgrade_tracker_section(tracker: dict[str, Any]) -> dict[str, Any]:
    """``tracker`` (a mapping) in today's nested layout; unchanged when it is already nested."""
    if not _is_flat(tracker):
        return dict(tracker)
    old, new = dict(tracker), {}
    sections: dict[str, dict[str, Any]] = {}

    def put(section: str, key: str, value: Any) -> None:
        sections.setdefault(section, {})[key] = value

    for key, (section, name) in _MOVED.items():
        if key in old:
            put(section, name, old.pop(key))
    if "calibration" in old:
        put("calibration", "enabled", bool(old.pop("calibration")))
    if "on_no_points" in old:
        policy = old.pop("on_no_points")
        put("empty_search", "enabled", policy != "network")
        if policy != "network":
            put("empty_search", "fallback", policy)
    if "climb_step_m" in old:
        step = float(old.pop("climb_step_m"))
        put("height_prior", "enabled", step >= 0)
        if step >= 0:
            put("height_prior", "step_m", step)
    if "adaptation_steps" in old:
        steps = int(old.pop("adaptation_steps"))
        put("adaptation", "enabled", steps > 0)
        if steps > 0:
            put("adaptation", "steps", steps)
    if "registration_below_points" in old:
        below = int(old.pop("registration_below_points"))
        put("registration_alone", "enabled", below > 0)
        if below > 0:
            put("registration_alone", "below_points", below)
    score = float(old.pop("registration_below_score", 0.0))
    compare = int(old.pop("registration_compare_points", 0))
    refine = int(old.pop("refinement_min_points", 0))
    put("registration", "enabled", score > 0 or compare > 0)
    put("registration", "below_score", score)
    put("registration", "compare_sparse", compare > 0)
    put("refinement", "enabled", refine > 0)
    if refine > 0 and compare > 0 and refine != compare:
        warnings.warn(
            f"a stored tracker section compares registration below {compare} first-box points "
            f"and refines from {refine}: one value (tracker.dense_points) now divides the two; "
            f"{refine} is kept",
            stacklevel=2,
        )
    if refine > 0 or compare > 0:
        new["dense_points"] = refine if refine > 0 else compare
    new.update(old)
    new.update(sections)
    return new


def upgrade_config(data: dict[str, Any]) -> dict[str, Any]:
    """A stored experiment config (mapping) with its tracker section upgraded."""
    tracker = data.get("tracker")
    if not isinstance(tracker, dict):
        return dict(data)
    return {**data, "tracker": upgrade_tracker_section(tracker)}
