"""Output files: written under a temporary name and renamed, so none is ever left half-written."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import ServoarmError


def write_text_atomically(path, text: str) -> None:
    """Write `text` (UTF-8) to `path` through a temporary file beside it and a rename."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise ServoarmError(f"{path}: cannot write ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError as exc:
        os.unlink(tmp)
        raise ServoarmError(f"{path}: cannot write ({exc.strerror})") from None
