"""Output files: written under a temporary name and renamed, so none is ever left half-written."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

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


def _replace_from_temporary(path: Path, write) -> None:
    """Call write(temporary path), then rename the temporary file to `path`."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def write_table(columns: dict, csv_path=None, parquet_path=None) -> None:
    """Write named columns (equal-length 1-D arrays) as CSV and/or Parquet, each atomically."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    table = pa.table({name: np.asarray(values) for name, values in columns.items()})
    try:
        if csv_path is not None:
            _replace_from_temporary(csv_path, lambda tmp: pacsv.write_csv(table, tmp))
        if parquet_path is not None:
            _replace_from_temporary(parquet_path, lambda tmp: pq.write_table(table, tmp))
    except OSError as exc:
        raise ServoarmError(f"cannot write {csv_path or parquet_path} ({exc.strerror or exc})") from None


def save_figure(figure, path, dpi: int = 100) -> None:
    """Save a matplotlib figure as PNG, atomically."""
    _replace_from_temporary(path, lambda tmp: figure.savefig(tmp, dpi=dpi, format="png"))
