"""Output files: written under a temporary name and renamed, so none is ever left half-written."""

from __future__ import annotations

import glob
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import ServoarmError

_UMASK = os.umask(0)
os.umask(_UMASK)


def replace_from_temporary(path, write) -> None:
    """Call write(temporary path) for a file beside `path`, then rename it to `path`; an
    OSError on the way becomes one message naming `path`, and no temporary file is left."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise ServoarmError(f"{path}: cannot write ({exc.strerror})") from None
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)  # as open() would have made it (mkstemp makes 0600)
        fd = os.open(tmp, os.O_RDONLY)  # on disk before the rename, so that a crash leaves no empty file
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException as exc:
        os.unlink(tmp)
        if isinstance(exc, OSError):
            raise ServoarmError(f"{path}: cannot write ({exc.strerror or exc})") from None
        raise


def write_text_atomically(path, text: str) -> None:
    """Write `text` (UTF-8) to `path` through a temporary file beside it and a rename."""
    replace_from_temporary(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def write_table(columns: dict, csv_path=None, parquet_path=None) -> None:
    """Write named columns (equal-length 1-D arrays) as CSV and/or Parquet, each atomically."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    table = pa.table({name: np.asarray(values) for name, values in columns.items()})
    if csv_path is not None:
        replace_from_temporary(csv_path, lambda tmp: pacsv.write_csv(table, tmp))
    if parquet_path is not None:
        # Dictionary encoding pays only for repeating values; float columns (nearly all values
        # distinct) are written plainly, about 5 times faster.
        dictionary = [
            name for name, column in zip(table.column_names, table.columns) if not pa.types.is_floating(column.type)
        ]
        replace_from_temporary(parquet_path, lambda tmp: pq.write_table(table, tmp, use_dictionary=dictionary))


def save_figure(figure, path, dpi: int = 100) -> None:
    """Save a matplotlib figure as PNG, atomically."""
    replace_from_temporary(path, lambda tmp: figure.savefig(tmp, dpi=dpi, format="png"))


def output_folder(path, what: str = "--out") -> Path:
    """The folder `path`, created if needed; `what` names it in the error message. An empty
    name (an unset shell variable) and the root of the file system are refused."""
    if not str(path).strip():
        raise ServoarmError(f"{what} '': an empty folder name (an unset variable?); name the folder to write into")
    out = Path(path)
    if out.resolve() == Path(out.resolve().anchor):
        raise ServoarmError(f"{what} {out}: the root of the file system; name a folder of its own")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ServoarmError(f"{what} {out}: cannot create the folder ({exc.strerror})") from None
    return out


def spare_inputs(folder, names, inputs, what: str = "--out") -> None:
    """Refuse to write the files `names` into `folder` if one of them is among `inputs` (the
    files the run reads, paths)."""
    read = {Path(p).resolve() for p in inputs}
    clash = [name for name in names if (Path(folder) / name).resolve() in read]
    if clash:
        raise ServoarmError(
            f"{what} {folder}: writing there would replace {', '.join(clash)}, which this run reads; "
            "choose another folder"
        )


def json_safe(value):
    """NaN and infinities (which JSON lacks) as None, in nested dicts and lists."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def json_text(data) -> str:
    """Indented JSON of `data`, NaN and infinities as null."""
    return json.dumps(json_safe(data), indent=2) + "\n"


def remove_files(folder: Path, names) -> None:
    """Remove the files `names` from `folder` where they are (the outputs of an earlier run),
    and the temporaries of them that a killed run left (``.<name>.<random>.tmp``)."""
    for name in names:
        for path in (Path(folder) / name, *Path(folder).glob(f".{glob.escape(name)}.*.tmp")):
            if not os.path.lexists(path):
                continue  # (unlink would fail in a read-only folder even for a file not there)
            try:
                path.unlink()
            except OSError as exc:
                raise ServoarmError(f"{path}: cannot remove this file of an earlier run ({exc.strerror})") from None
