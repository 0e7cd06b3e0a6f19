"""Reading small text and JSON files of a dataset with the project's error types."""

from __future__ import annotations

import json
from pathlib import Path

from mcstn.errors import DataError


def read_text(path: str | Path, error: type[DataError], what: str) -> str:
    """The UTF-8 text of ``path``; a missing or unreadable file raises ``error`` naming it."""
    path = Path(path)
    try:
        return path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read {what} ({exc})") from None


def read_json_list(path: str | Path, what: str, error: type[DataError] = DataError) -> list:
    """The JSON list stored in ``path``; a missing, unreadable or malformed file, or one that
    holds anything but a list, raises ``error`` naming it and ``what`` it should be."""
    path = Path(path)
    text = read_text(path, error, what)
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise error(f"{path}: cannot read {what} ({exc})") from None
    if not isinstance(data, list):
        raise error(f"{path}: a {what} must be a JSON list")
    return data
