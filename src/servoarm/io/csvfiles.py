"""CSV files whose header names each column with its unit (``x_mm``, ``t_s``, ``q1_deg``), read
into SI arrays with one clear message for any fault (file, line, column, value)."""

from __future__ import annotations

import csv
import math
from array import array

import numpy as np

from .errors import ServoarmError, shown
from .plausible import check_angles, check_lengths

LENGTH = {"m": 1.0, "mm": 1e-3}
ANGLE = {"rad": 1.0, "deg": np.pi / 180}
TIME = {"s": 1.0}
TORQUE = {"Nm": 1.0}


MAX_ROWS = 5_000_000  # 10^6 measured rows (over an hour at 250 Hz) are ordinary


def _unit_header(path, header: list[str], columns: dict[str, dict[str, float]], allowed_text: str):
    """The column names and their factors to SI. A file whose header names none of the
    allowed columns is not of this kind: refused without quoting any of it."""
    parsed = []
    for h in header:
        name, _, unit = h.rpartition("_")
        parsed.append((name, columns[name][unit]) if name in columns and unit in columns[name] else None)
    if not any(parsed):
        raise ServoarmError(
            f"{path}: not a CSV file of this kind: its first line names none of the columns {allowed_text}"
        )
    names = []
    for i, (h, p) in enumerate(zip(header, parsed)):
        if p is None or p[0] in names:
            raise ServoarmError(f"{path}: column {i + 1} {shown(h)} is not one of {allowed_text} (each once)")
        names.append(p[0])
    return names, [p[1] for p in parsed]


def read_unit_csv(path, columns: dict[str, dict[str, float]], allowed_text: str) -> dict[str, np.ndarray]:
    """The columns of a CSV file as SI arrays by name. `columns` maps each allowed name to its
    units and their factors to SI; a header cell is ``<name>_<unit>``, each name at most once.
    `allowed_text` describes the allowed columns in the error message. Blank lines are skipped;
    at most MAX_ROWS rows. A plain file of numbers is read by pyarrow (10^6 rows in about a
    second); any other is read row by row, which finds the line and cell at fault."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            header = [h.strip() for h in next((row for row in reader if any(c.strip() for c in row)), [])]
            header_line = reader.line_num
    except OSError as exc:
        raise ServoarmError(f"{path}: cannot read the CSV file ({exc.strerror})") from None
    except (UnicodeDecodeError, csv.Error):
        raise ServoarmError(f"{path}: not a readable CSV text file") from None
    if not header:
        raise ServoarmError(f"{path}: needs a header and at least one row of values")
    names, scale = _unit_header(path, header, columns, allowed_text)
    table = _plain_numbers(path, len(header)) if header_line == 1 else None
    if table is None:
        table = _checked_rows(path, header)
    out = {name: table[:, i] * s for i, (name, s) in enumerate(zip(names, scale))}
    for family, check in ((LENGTH, check_lengths), (ANGLE, check_angles)):
        given = [(h, out[n]) for h, n in zip(header, names) if columns[n] is family]
        if given:
            check(np.concatenate([v for _, v in given]), f"{path}: columns {', '.join(shown(h) for h, _ in given)}")
    return out


def _plain_numbers(path, width: int) -> np.ndarray | None:
    """The rows after the first line as an (n, width) array, if pyarrow reads them all as
    finite numbers and there are 1 to MAX_ROWS of them; else None."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    names = [f"c{i}" for i in range(width)]
    try:
        table = pacsv.read_csv(
            path,
            read_options=pacsv.ReadOptions(column_names=names, skip_rows=1),
            convert_options=pacsv.ConvertOptions(column_types={n: pa.float64() for n in names}),
        )
    except (pa.ArrowException, OSError):
        return None
    values = (
        np.column_stack([table.column(n).to_numpy(zero_copy_only=False) for n in names]) if table.num_rows else None
    )
    if values is None or len(values) > MAX_ROWS or not np.all(np.isfinite(values)):
        return None
    return values


def _checked_rows(path, header: list[str]) -> np.ndarray:
    """The rows after the header, one at a time into a flat buffer (8 bytes a value), with a
    message naming the line and cell of the first fault."""
    values, n = array("d"), 0
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            rows = (row for row in reader if any(cell.strip() for cell in row))
            next(rows)
            for row in rows:
                if len(row) != len(header):
                    raise ServoarmError(f"{path}:{reader.line_num}: {len(row)} values, {len(header)} expected")
                n += 1
                if n > MAX_ROWS:
                    raise ServoarmError(f"{path}: more than {MAX_ROWS} rows")
                try:
                    values.extend(map(float, row))
                except ValueError:
                    c = next(i for i, x in enumerate(row) if not _is_number(x))
                    raise ServoarmError(
                        f"{path}:{reader.line_num}: column {shown(header[c])} holds {shown(row[c])}, not a number"
                    ) from None
                if not all(map(math.isfinite, values[-len(header) :])):
                    c = next(i for i, x in enumerate(row) if not math.isfinite(float(x)))
                    raise ServoarmError(
                        f"{path}:{reader.line_num}: column {shown(header[c])} holds "
                        f"{row[c].strip()}, not a finite number"
                    )  # float() took it: no control characters
    except OSError as exc:
        raise ServoarmError(f"{path}: cannot read the CSV file ({exc.strerror})") from None
    except (UnicodeDecodeError, csv.Error):
        raise ServoarmError(f"{path}: not a readable CSV text file") from None
    if n < 1:
        raise ServoarmError(f"{path}: needs a header and at least one row of values")
    return np.frombuffer(values, dtype=float).reshape(n, len(header))


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def increasing_times(path, t: np.ndarray) -> None:
    """Times must increase from row to row, over at least two rows."""
    if len(t) < 2 or np.any(np.diff(t) <= 0):
        raise ServoarmError(f"{path}: the times in t_s must increase from row to row, over at least two rows")
