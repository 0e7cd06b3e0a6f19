"""How ``mcstn track`` builds its trackers: the method (MCSTN or a non-learned tracker of
:mod:`mcstn.tracking.baselines`), the weights per class, and the tracker config
(``--on-no-points``, ``--set tracker.KEY=VALUE``)."""

from __future__ import annotations

from mcstn.cli.checkpoint_arg import check_checkpoint
from mcstn.errors import ConfigError

METHODS = ("mcstn", "registration", "kalman", "previous")
# display names (the rows of eval / demo tables; the method of a Rerun recording)
METHOD_NAMES = {
    "mcstn": "MCSTN",
    "registration": "Registration (ICP)",
    "kalman": "Kalman (CV)",
    "previous": "Previous box",
}
# class of a --boxes row -> shipped weights used when --checkpoint does not name them
CLASS_WEIGHTS = {
    "Car": "synthetic-car",
    "Van": "synthetic-car",
    "Pedestrian": "synthetic-pedestrian",
    "Cyclist": "synthetic-pedestrian",
}


def parse_checkpoints(text: str | None) -> dict[str | None, str]:
    """``--checkpoint``: ``"a.pt"`` -> {None: "a.pt"} (every object), ``"Car=a,Van=b"`` ->
    {"Car": "a", "Van": "b"} (classes named case-insensitively as in CLASS_WEIGHTS)."""
    if not text:
        return {}
    if "=" not in text:
        return {None: check_checkpoint(text)}
    out: dict[str | None, str] = {}
    for item in text.split(","):
        category, sep, source = (part.strip() for part in item.partition("="))
        if not sep or not category or not source:
            raise ConfigError(
                f"--checkpoint {text!r}: expected one checkpoint or CLASS=NAME pairs "
                "separated by commas, e.g. --checkpoint Car=synthetic-car,Van=my_van.pt"
            )
        out[canonical_class(category)] = check_checkpoint(source)
    return out


def canonical_class(name: str) -> str:
    """``"car"`` -> ``"Car"`` for the classes of CLASS_WEIGHTS; other names as given."""
    return next((c for c in CLASS_WEIGHTS if c.lower() == name.strip().lower()), name.strip())


def checkpoint_for(category: str | None, checkpoints: dict[str | None, str]) -> str:
    """The weights of an object of ``category``: ``--checkpoint``'s choice, else the class's
    shipped weights."""
    if None in checkpoints:
        return checkpoints[None]
    if category in checkpoints:
        return checkpoints[category]
    if category in CLASS_WEIGHTS:
        return CLASS_WEIGHTS[category]
    shipped = ", ".join(f"{c}: {w}" for c, w in CLASS_WEIGHTS.items())
    raise ConfigError(
        f"no weights for class {category!r} (shipped per class: {shipped}); choose them with "
        f"--checkpoint {category}=NAME_OR_FILE"
    )


def run_overrides(on_no_points: str | None, overrides: list[str]) -> list[str]:
    """The ``--set`` values of a track run, ``--on-no-points`` included as the
    ``tracker.empty_search`` section (checked against the network by
    :func:`mcstn.model.checkpoints.network_config_for_run` when it loads)."""
    if on_no_points is None:
        return list(overrides)
    if on_no_points == "network":
        return [*overrides, "tracker.empty_search.enabled=false"]
    empty = ["tracker.empty_search.enabled=true", f"tracker.empty_search.fallback={on_no_points}"]
    return [*overrides, *empty]


class TrackerFactory:
    """New trackers of one method; MCSTN networks are loaded once per checkpoint and shared
    (a tracker keeps its own state, so each object's results are those of a one-object run)."""

    def __init__(self, method: str, checkpoints, device, on_no_points=None, overrides=()):
        if method not in METHODS:
            raise ConfigError(f"--method {method!r}: use one of {', '.join(METHODS)}")
        self.method = method
        self.checkpoints = checkpoints
        self.device = device
        self.on_no_points = on_no_points
        self.overrides = list(overrides)
        self._networks: dict[str, tuple] = {}
        if method != "mcstn" and (overrides or on_no_points):
            raise ConfigError(
                "--set tracker.* and --on-no-points configure --method mcstn only "
                f"(--method {method} has its own fixed settings)"
            )

    @property
    def seed(self) -> int | None:
        """The ``init`` seed: MCSTN's is its config's ``tracker.seed`` (None); the registration
        tracker's point thinning is seeded with 0 so runs repeat."""
        return None if self.method == "mcstn" else 0

    def frame_interval(self, tracker) -> float:
        """Seconds between two scans at the nominal rate: an MCSTN tracker's
        ``tracker.frame_interval_s``; 0.1 for the non-learned trackers."""
        if self.method != "mcstn":
            return 0.1
        return float(tracker.tracker_config.frame_interval_s)

    def new(self, category: str | None = None):
        """A tracker for one object of ``category`` (``init(points, box)``, ``track(points)``)."""
        if self.method != "mcstn":
            from mcstn.tracking.baselines import KalmanTracker, PreviousBoxTracker
            from mcstn.tracking.registration_tracker import RegistrationTracker as Registration

            kinds = {"registration": Registration, "kalman": KalmanTracker}
            return kinds.get(self.method, PreviousBoxTracker)()
        from mcstn.tracking import Tracker

        model, cfg = self.network(category)
        return Tracker(model, cfg, self.device)

    def network(self, category: str | None = None):
        """(model, the run's config) of ``category``'s checkpoint, loaded once."""
        source = checkpoint_for(category, self.checkpoints)
        if source not in self._networks:
            from mcstn.model.checkpoints import load_network

            sets = run_overrides(self.on_no_points, self.overrides)
            self._networks[source] = load_network(source, self.device, sets)
        return self._networks[source]
