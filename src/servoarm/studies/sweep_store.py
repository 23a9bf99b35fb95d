"""The sweep's dataset: one Parquet file per finished run (runs/RUN_ID.parquet), written whole or
not at all, read back to resume a sweep and to build its summary."""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..io.errors import ServoarmError
from .sweep_build import Run, Sweep
from .sweep_spec import VALUE_NAMES, VALUES, flatten


RECORD = ("status", *VALUE_NAMES, "error", "wall_time_s")  # what a worker returns for a run


def _arrow_type(kind: str):
    import pyarrow as pa

    return {"float": pa.float64(), "int": pa.int64(), "bool": pa.bool_(), "string": pa.string()}[kind]


class RunStore:
    """DIR/runs/RUN_ID.parquet, one row each: run_id, the parameter columns, RECORD and
    `parameters` (the varied fields' values as JSON). Each file appears whole (temp + rename)."""

    def __init__(self, out: Path, sweep: Sweep):
        import pyarrow as pa
        from ..io.files import output_folder

        self.folder = output_folder(Path(out) / "runs")
        self.sweep = sweep
        kinds = {name: ("int" if kind is int else "float") for name, kind in VALUES}
        self.schema = pa.schema(
            [("run_id", pa.string())]
            + [(c, _arrow_type(k)) for c, k in sweep.columns.items()]
            + [("status", pa.string())]
            + [(n, _arrow_type(kinds[n])) for n in VALUE_NAMES]
            + [("error", pa.string()), ("wall_time_s", pa.float64()), ("parameters", pa.string())]
        )

    def path(self, run_id: str) -> Path:
        return self.folder / f"{run_id}.parquet"

    def done(self) -> set[str]:
        """The ids of the runs with a file. A file without Parquet's marks at both ends (emptied,
        or text) is taken as not recorded: the run is done again and replaces it."""
        return {p.stem for p in self.folder.glob("*.parquet") if _parquet_marks(p)}

    def _row(self, run: Run, record: dict) -> dict:
        flat = {k: v for n in self.sweep.fields for k, v in flatten(run.parameters[n], n).items()}
        flat = {
            c: (v if self.sweep.columns[c] != "string" or v is None else v if isinstance(v, str) else json.dumps(v))
            for c, v in flat.items()
        }
        return {"run_id": run.id, **flat, **record, "parameters": json.dumps(run.parameters)}

    def write(self, run: Run, record: dict) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq
        from ..io.files import replace_from_temporary

        table = pa.Table.from_pylist([self._row(run, record)], schema=self.schema)
        replace_from_temporary(self.path(run.id), lambda tmp: pq.write_table(table, tmp))

    def read(self):
        """The sweep's runs that have a file, in the sweep's order, as a pyarrow Table (parameter
        columns from the sweep, the rest from the files)."""
        import pyarrow as pa
        import pyarrow.dataset as ds

        done = self.done()
        runs = [r for r in self.sweep.runs if r.id in done]
        rows = {}
        if runs:
            try:
                table = ds.dataset([str(self.path(r.id)) for r in runs], format="parquet").to_table(
                    columns=["run_id", *RECORD]
                )
            except (pa.ArrowException, OSError):
                raise ServoarmError(self._damaged([self.path(r.id) for r in runs])) from None
            rows = {row["run_id"]: row for row in table.to_pylist()}
        return pa.Table.from_pylist(
            [self._row(r, {k: rows[r.id][k] for k in RECORD}) for r in runs], schema=self.schema
        )

    def _damaged(self, paths) -> str:
        """The message that names the first run file that pyarrow cannot read."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        for path in paths:
            try:
                pq.read_table(path, columns=["run_id", *RECORD])
            except (pa.ArrowException, OSError):
                break
        return f"{path}: a damaged run file that cannot be read; delete it, and the same command does that run again"


def _parquet_marks(path: Path) -> bool:
    """Whether the file begins and ends with Parquet's 'PAR1' (a cheap test for a whole file)."""
    try:
        with open(path, "rb") as f:
            head = f.read(4)
            f.seek(-4, os.SEEK_END)
            return head == b"PAR1" and f.read(4) == b"PAR1"
    except OSError:  # shorter than 4 bytes, or unreadable
        return False
