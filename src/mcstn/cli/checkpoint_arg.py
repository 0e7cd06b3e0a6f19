"""``--checkpoint`` values checked before loading: a file that is a torch checkpoint, or the
name of a shipped model; other values get a one-line error that lists the shipped names."""

from __future__ import annotations

from pathlib import Path

from mcstn.errors import CheckpointError

ZIP_MAGIC = b"PK\x03\x04"  # torch.save's (zip) format, also when truncated
PICKLE_MAGIC = b"\x80"  # torch's legacy (pickle) format


def shipped_names() -> list[str]:
    """Names of the models shipped inside the package (``mcstn model weights``)."""
    from mcstn.model.checkpoints import pretrained_models

    return sorted(pretrained_models())


def check_checkpoint(source: str) -> str:
    """``source`` unchanged when it is a torch file or a shipped model name; else a
    :class:`CheckpointError` of one line saying what ``--checkpoint`` takes."""
    path = Path(source)
    names = shipped_names()
    takes = (
        "--checkpoint takes a .pt file of mcstn train / mcstn export or a shipped model: "
        f"{', '.join(names) or 'none'} (mcstn model weights lists them)"
    )
    if path.is_file():
        with path.open("rb") as f:
            head = f.read(4)
        if head and not (head.startswith(ZIP_MAGIC) or head.startswith(PICKLE_MAGIC)):
            kind = "a text file" if _is_text(path) else "not a torch file"
            raise CheckpointError(f"{source}: not a checkpoint ({kind}); {takes}")
        return source
    if path.exists():
        raise CheckpointError(f"{source}: a folder, not a checkpoint; {takes}")
    if source in names:
        return source
    raise CheckpointError(f"{source}: no such file or shipped model; {takes}")


def _is_text(path: Path) -> bool:
    with path.open("rb") as f:
        head = f.read(512)
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return True
