"""The project's own exception types. Every bad input surfaces as one of these."""


class MCSTNError(Exception):
    """Base class of every error this package raises on purpose."""


class ConfigError(MCSTNError, ValueError):
    """A configuration file or override is invalid (unknown key, wrong type, impossible value)."""


class DataError(MCSTNError, ValueError):
    """A data file (scan, label, calibration, dataset table) is missing or malformed."""


class ScanError(DataError):
    """A point-cloud file is missing, truncated or unreadable."""


class LabelError(DataError):
    """A label file has a malformed line."""


class CalibrationError(DataError):
    """A calibration file lacks a key or holds an unusable matrix."""


class CheckpointError(MCSTNError, ValueError):
    """A checkpoint is truncated, corrupted or belongs to another configuration."""


class TrackerInputError(MCSTNError, ValueError):
    """The tracker was given points or a box it cannot use."""
