"""mcstn: the multi-correlation Siamese transformer for 3D single-object tracking in LiDAR."""

__version__ = "0.1.0"

__all__ = ["Tracker", "__version__"]


def __getattr__(name):  # lazy: `import mcstn` stays light (no torch import)
    if name == "Tracker":
        from mcstn.tracking import Tracker

        return Tracker
    raise AttributeError(name)
