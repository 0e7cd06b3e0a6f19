"""Reading small text files of a dataset with the project's error types."""

from __future__ import annotations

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
