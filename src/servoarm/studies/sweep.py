"""Parameter sweeps: one base job, the fields to vary (grids, zipped lists, seeded random
samples), every run on Dask's distributed scheduler, each finished run written at once::

    format: servoarm-sweep/1
    job: lin-job.yaml                       # a job file (relative to this file), or the job inline
    vary:                                   # the runs are the product of the blocks
      - grid: {controller.axes.0.K_v: [10, 20, 40], task.limits.path_speed: [250, 500]}
      - zip: {payload.mass: [0, 50], payload.com: [[0, 0, 0.1], [0, 0, 0.2]]}
      - random: {seed: 1, samples: 5, fields: {controller.axes.1.K_v: {uniform: [10, 40]}}}

A field is a dotted path into the job (`controller.axes.0.K_v`, `task.start.pose`,
`task.start.pose.2`); its values are in the job field's own units (the task's `units` block for
task fields, SI elsewhere). The output folder holds `runs/RUN_ID.parquet` (one row per finished
run: its parameters, its summary values and its error, if any), `summary.csv`, `sweep.json` and
PNG plots of the summary values against the varied fields. See docs/sweep-files.md.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import statistics
import time
import types
import typing
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from pydantic import BaseModel, Field, FiniteFloat, ValidationError, model_validator
from pydantic.fields import FieldInfo

from ..io.errors import ServoarmError
from ..io.yamlfiles import describe_error, load_yaml, read_text_file, validate_mapping, validate_yaml, yaml_line_numbers
from ..io.schema import Strict, Text

FORMAT = "servoarm-sweep/1"
MAX_RUNS = 1_000_000

# The summary values of one run, each a column of the dataset: (name, float or int).
VALUES = (("duration_s", float),
          *((f"{kind}_deviation_{axis}_mm", float) for kind in ("max", "rms") for axis in "xyz"),
          ("max_distance_mm", float), ("max_orientation_deviation_deg", float),
          ("rms_orientation_deviation_deg", float), ("peak_start_deviation_mm", float),
          ("max_overshoot_mm", float), ("final_settling_time_s", float),
          *((f"peak_motor_torque{j}_Nm", float) for j in range(1, 7)),
          ("limits_reached", int))
VALUE_NAMES = tuple(name for name, _ in VALUES)
RECORD = ("status", *VALUE_NAMES, "error", "wall_time_s")  # what a worker returns for a run


# ---------------------------------------------------------------------------------------------
# The sweep file
# ---------------------------------------------------------------------------------------------

Bounds = Annotated[list[Union[FiniteFloat, list[FiniteFloat]]], Field(min_length=2, max_length=2)]
DISTRIBUTIONS = ("uniform", "log_uniform", "normal", "integers", "choice")


def bounds(pair: list) -> tuple[np.ndarray, np.ndarray]:
    """[low, high] (numbers, or lists of one length) as two arrays of one shape."""
    try:
        return np.broadcast_arrays(np.asarray(pair[0], float), np.asarray(pair[1], float))
    except ValueError:
        raise ValueError(f"{pair}: give two numbers, or two lists of one length") from None


class DistributionSpec(Strict):
    """One random field: exactly one of uniform [low, high], log_uniform [low, high] (low > 0),
    normal [mean, standard deviation], integers [low, high] (both included), choice [values].
    Bounds may be lists (one draw per element, e.g. for a pose)."""

    uniform: Optional[Bounds] = None
    log_uniform: Optional[Bounds] = None
    normal: Optional[Bounds] = None
    integers: Optional[Annotated[list[int], Field(min_length=2, max_length=2)]] = None
    choice: Optional[Annotated[list[Any], Field(min_length=1)]] = None

    @model_validator(mode="after")
    def _one(self):
        given = [k for k in DISTRIBUTIONS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of {', '.join(DISTRIBUTIONS)}")
        if given[0] == "choice":
            return self
        pair = getattr(self, given[0])
        lo, hi = bounds(pair)
        if given[0] == "normal" and np.any(hi < 0):
            raise ValueError(f"normal {pair}: the standard deviation must not be negative")
        if given[0] != "normal" and np.any(lo > hi):
            raise ValueError(f"{given[0]} {pair}: low must not be above high")
        if given[0] == "log_uniform" and np.any(lo <= 0):
            raise ValueError(f"log_uniform {pair}: low must be above 0")
        return self


class RandomSpec(Strict):
    seed: Annotated[int, Field(ge=0)]
    samples: Annotated[int, Field(ge=1, le=MAX_RUNS)]
    fields: Annotated[dict[str, DistributionSpec], Field(min_length=1)]


class BlockSpec(Strict):
    """One block of variations: a grid (every combination), zipped lists (equal lengths, walked
    together) or random samples."""

    grid: Optional[Annotated[dict[str, Annotated[list[Any], Field(min_length=1)]], Field(min_length=1)]] = None
    zip: Optional[Annotated[dict[str, Annotated[list[Any], Field(min_length=1)]], Field(min_length=1)]] = None
    random: Optional[RandomSpec] = None

    @model_validator(mode="after")
    def _one(self):
        if sum(x is not None for x in (self.grid, self.zip, self.random)) != 1:
            raise ValueError("give exactly one of 'grid', 'zip' or 'random'")
        if self.zip is not None and len({len(v) for v in self.zip.values()}) > 1:
            lengths = {k: len(v) for k, v in self.zip.items()}
            raise ValueError(f"the lists of a 'zip' must have one length, not {lengths}")
        return self


class SweepSpec(Strict):
    format: Literal["servoarm-sweep/1"]
    name: Text = ""
    job: Union[Annotated[str, Field(min_length=1)], dict[str, Any]]
    vary: Annotated[list[BlockSpec], Field(min_length=1)]
    plot_values: Annotated[list[Literal[VALUE_NAMES]], Field(min_length=1)] = (  # type: ignore[valid-type]
        ["max_distance_mm", "max_orientation_deviation_deg"])


# ---------------------------------------------------------------------------------------------
# Field paths into a job
# ---------------------------------------------------------------------------------------------

def parse_path(text: str) -> tuple[str, ...]:
    """'controller.axes[0].K_v' or 'controller.axes.0.K_v' as ('controller', 'axes', '0', 'K_v')."""
    parts = tuple(text.replace("[", ".").replace("]", "").split("."))
    if not text or any(p == "" for p in parts):
        raise ValueError(f"'{text}' is no field path (names and list indices joined by dots)")
    return parts


def _unwrap(annotation, metadata=()) -> tuple[Any, Optional[int]]:
    """A field's type without Optional and Annotated, and its fixed length (None if it has none)."""
    meta = list(metadata)
    while True:
        origin = typing.get_origin(annotation)
        if origin is Annotated:
            annotation, *extra = typing.get_args(annotation)
            meta += extra
        elif origin in (Union, types.UnionType):
            args = [a for a in typing.get_args(annotation) if a is not type(None)]
            if len(args) != 1:
                return annotation, None
            annotation = args[0]
        else:
            break
    meta += [m for info in meta if isinstance(info, FieldInfo) for m in info.metadata]
    lo = max((m.min_length for m in meta if hasattr(m, "min_length")), default=None)
    hi = min((m.max_length for m in meta if hasattr(m, "max_length")), default=None)
    return annotation, (hi if lo is not None and lo == hi else None)


def _step(kind, length: Optional[int], part: str, here, where: str):
    """One part of a path: its key into `here` (a mapping or a list of the type `kind`, of
    fixed `length` or None) and the type and fixed length of what it leads to."""
    if isinstance(kind, type) and issubclass(kind, BaseModel):
        if part not in kind.model_fields:
            raise ValueError(f"'{part}' is no field of {where} (allowed: {', '.join(kind.model_fields)})")
        info = kind.model_fields[part]
        return (part, *_unwrap(info.annotation, info.metadata))
    if typing.get_origin(kind) is list:
        if not part.isdigit():
            raise ValueError(f"{where} is a list: '{part}' is no index (0, 1, ...)")
        size = length if length is not None else len(here)
        if int(part) >= size:
            raise ValueError(f"{where} has {size} entries: index {part} is beyond them")
        return (int(part), *_unwrap(typing.get_args(kind)[0]))
    if typing.get_origin(kind) is dict:
        return (part, *_unwrap(typing.get_args(kind)[1]))
    raise ValueError(f"{where} is a single value: it has no field '{part}'")


def place(data: dict, parts: tuple[str, ...], value, model: type[BaseModel]) -> None:
    """Set the field at `parts` of the mapping `data` (a `model` as read from YAML) to `value`,
    making the mappings and fixed-length lists on the way that `data` leaves out. Raises
    ValueError naming the part of the path that `model` does not have."""
    here, kind, length = data, model, None
    for i, part in enumerate(parts):
        key, kind, length = _step(kind, length, part, here, ".".join(parts[:i]) or "the job")
        if i == len(parts) - 1:
            here[key] = copy.deepcopy(value)
            return
        child = here[key] if isinstance(here, list) or key in here else None
        if not isinstance(child, (dict, list)):  # left out (or null) in the job: made here
            child = ([None] * (length or 0)) if typing.get_origin(kind) is list else {}
            here[key] = child
        here = child


def flatten(value, prefix: str) -> dict[str, Any]:
    """A parameter value as scalar columns named by their dotted paths ('task.start.pose.0', ...)."""
    if isinstance(value, dict):
        return {k: v for key, item in value.items() for k, v in flatten(item, f"{prefix}.{key}").items()}
    if isinstance(value, list):
        return {k: v for i, item in enumerate(value) for k, v in flatten(item, f"{prefix}.{i}").items()}
    return {prefix: value}


# ---------------------------------------------------------------------------------------------
# Variations
# ---------------------------------------------------------------------------------------------

def _unit_draws(rng: np.random.Generator, n: int) -> np.ndarray:
    """n numbers in (0, 1) from the generator's raw 64-bit stream (which numpy keeps stable
    across versions, unlike its distributions)."""
    raw = rng.bit_generator.random_raw(n).astype(np.uint64)
    return ((raw >> np.uint64(11)).astype(float) + 0.5) * 2.0 ** -53


def _draw(spec: DistributionSpec, rng: np.random.Generator):
    """One sample of a random field: a float, an int, a list of them, or one of the choices."""
    if spec.choice is not None:
        return copy.deepcopy(spec.choice[int(_unit_draws(rng, 1)[0] * len(spec.choice))])
    kind = next(k for k in DISTRIBUTIONS if getattr(spec, k) is not None)
    a, b = bounds(getattr(spec, kind))
    u = _unit_draws(rng, a.size).reshape(a.shape)
    if kind == "uniform":
        x = a + (b - a) * u
    elif kind == "log_uniform":
        x = np.exp(np.log(a) + (np.log(b) - np.log(a)) * u)
    elif kind == "normal":
        x = np.array([statistics.NormalDist(m, s).inv_cdf(p) if s > 0 else m
                      for m, s, p in zip(a.ravel(), b.ravel(), u.ravel())]).reshape(a.shape)
    else:
        x = np.minimum(np.floor(a + (b - a + 1) * u), b).astype(int)
    return x.tolist()


def block_values(block: BlockSpec) -> list[dict[str, Any]]:
    """The parameter sets of one block, each {field path: value}, in a stable order."""
    if block.grid is not None:
        names = list(block.grid)
        return [dict(zip(names, combo)) for combo in itertools.product(*block.grid.values())]
    if block.zip is not None:
        return [dict(zip(block.zip, values)) for values in zip(*block.zip.values())]
    rng = np.random.Generator(np.random.PCG64(block.random.seed))
    return [{name: _draw(dist, rng) for name, dist in block.random.fields.items()}
            for _ in range(block.random.samples)]


# ---------------------------------------------------------------------------------------------
# A loaded sweep
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Run:
    """One run of a sweep: its id (a hash of the whole job it runs) and the varied fields' values."""

    id: str
    parameters: dict


@dataclass
class Sweep:
    name: str
    source: str  # the base job's source, for messages
    folder: Path  # the job's folder: its relative paths (robot file, task CSVs) start here
    base: dict  # the base job as a mapping
    paths: dict[str, tuple]  # the varied fields, in the file's order: name -> parsed path
    runs: list[Run]
    plot_values: list[str]
    columns: dict[str, str] = field(default_factory=dict)  # parameter column -> "float", "int", "bool" or "string"

    @property
    def fields(self) -> list[str]:
        return list(self.paths)

    def job(self, run: Run) -> dict:
        """The run's job: the base with the run's values in place."""
        return job_with(self.base, run.parameters, self.paths)


def _run_id(job: dict, inputs_digest: str) -> str:
    text = json.dumps({"job": job, "inputs": inputs_digest}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _inline_task(job: dict, folder: Path) -> dict:
    """The job with its task file's fields inline (task CSV paths made absolute), so that task
    fields can be varied and the run id covers the task."""
    from ..motion.task import FORMAT as TASK_FORMAT, TaskSpec
    path = folder / job["task_file"]
    text = read_text_file(path, "task")
    validate_yaml(TaskSpec, text, str(path), "task", TASK_FORMAT)
    task = load_yaml(text, str(path))
    task.pop("format")
    for move in task["moves"]:
        if move.get("csv") is not None:
            move["csv"] = str((path.parent / move["csv"]).resolve())
    return {**{k: v for k, v in job.items() if k != "task_file"}, "task": task}


def _base_job(spec: SweepSpec, source: str, folder: Path) -> tuple[dict, str, Path]:
    """The base job as a mapping, validated (and loaded once, so that a broken base fails here),
    its source name and its folder."""
    from ..twin.job import FORMAT as JOB_FORMAT, Job, JobSpec
    if isinstance(spec.job, str):
        path = folder / spec.job
        text = read_text_file(path, "job")
        job_spec = validate_yaml(JobSpec, text, str(path), "job", JOB_FORMAT)
        data, job_source, job_folder = load_yaml(text, str(path)), str(path), path.parent
    else:
        job_source, job_folder, data = f"{source}: job", folder, spec.job
        job_spec = validate_mapping(JobSpec, data, job_source)
    Job(job_spec, job_source, job_folder)
    if data.get("task_file") is not None:
        data = _inline_task(data, job_folder)
    return data, job_source, job_folder.resolve()


def _inputs_digest(job: dict, folder: Path, file_digests: dict) -> str:
    """sha256 over what a run reads besides its job: servoarm's version, the robot file
    (bundled or not) and the task's path CSVs, so that a changed input never reuses a result.
    file_digests caches each file's hash by path."""
    from importlib.metadata import version
    from ..model.robot import bundled_robot_files
    files = [bundled_robot_files().get(job["robot"], folder / job["robot"])]
    files += [folder / m["csv"] for m in job.get("task", {}).get("moves", []) if m.get("csv")]
    parts = [version("servoarm")]
    for path in map(Path, files):
        if path not in file_digests:
            file_digests[path] = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else ""
        parts.append(file_digests[path])
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _column_kind(values: list) -> str:
    given = [v for v in values if v is not None]
    if given and all(isinstance(v, bool) for v in given):
        return "bool"
    if given and all(isinstance(v, int) and not isinstance(v, bool) for v in given):
        return "int"
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in given):
        return "float"
    return "string"


class _Where:
    """Line numbers of a sweep file's fields, for messages 'FILE:LINE: field ...'."""

    def __init__(self, text: str, source: str, spec: SweepSpec):
        self.lines, self.source = yaml_line_numbers(text), source
        self.blocks = {name: (i, kind) for i, b in enumerate(spec.vary)
                       for kind in ("grid", "zip", "random") if getattr(b, kind) is not None
                       for name in (getattr(b, kind) if kind != "random" else b.random.fields)}

    def __call__(self, name: str) -> str:
        i, kind = self.blocks[name]
        loc = ("vary", i, kind) + (("fields",) if kind == "random" else ()) + (name,)
        line = next((self.lines[loc[:n]] for n in range(len(loc), -1, -1) if loc[:n] in self.lines), None)
        field_name = f"vary[{i}].{kind}." + ("fields." if kind == "random" else "") + name
        return f"{self.source}:{line}: field '{field_name}'" if line else f"{self.source}: field '{field_name}'"


def _check_fields(names: list[str], where: _Where) -> dict[str, tuple]:
    """The parsed paths; no field twice, and none inside another."""
    paths = {}
    for name in names:
        if name in paths:
            raise ServoarmError(f"{where(name)}: varied in two blocks (each field once)")
        try:
            paths[name] = parse_path(name)
        except ValueError as exc:
            raise ServoarmError(f"{where(name)}: {exc}") from None
    for a, b in itertools.permutations(paths, 2):
        if paths[b][:len(paths[a])] == paths[a]:
            raise ServoarmError(f"{where(b)}: varied already as part of '{a}' (each field once)")
    return paths


def job_with(base: dict, values: dict, paths: dict, where=None) -> dict:
    """A copy of the job mapping `base` with `values` ({field name: value}) placed at `paths`
    ({field name: parsed path}); where(name) names a field in the error message."""
    from ..twin.job import JobSpec
    job = copy.deepcopy(base)
    for name, value in values.items():
        try:
            place(job, paths[name], value, JobSpec)
        except ValueError as exc:
            raise ServoarmError(f"{where(name) if where else name}: {exc}") from None
    return job


def _refusal(exc: ValidationError, values: dict, paths: dict, where: _Where) -> str:
    """Why the job schema refuses a run's job, at the varied field the error lies under."""
    lines = []
    for e in exc.errors():
        loc = tuple(str(p) for p in e["loc"] if not str(p).startswith("function-"))
        name = next((n for n, p in paths.items() if p[:len(loc)] == loc or loc[:len(p)] == p), None)
        why = describe_error(e, "the job", {}).removeprefix("the job: ")
        if name is None:
            lines.append(f"the job with {json.dumps(values)}: {why}")
        else:
            lines.append(f"{where(name)} = {json.dumps(values[name])}: the job refuses it: {why}")
    return "\n".join(lines)


def parse_sweep(text: str, source: str, folder: Path, progress=None) -> Sweep:
    """A sweep from its YAML text; every run's job is checked against the job schema here, so
    that a bad field path or value is refused before any run. progress(checked, total) is
    called as the runs are checked (a million take minutes)."""
    from ..twin.job import JobSpec
    spec = validate_yaml(SweepSpec, text, source, "sweep", FORMAT)
    where = _Where(text, source, spec)
    sets = [block_values(b) for b in spec.vary]
    total = math.prod(len(s) for s in sets)
    if total > MAX_RUNS:
        raise ServoarmError(f"{source}: field 'vary': {total} runs, at most {MAX_RUNS} allowed")
    names = [n for s in sets for n in s[0]]
    paths = _check_fields(names, where)
    base, job_source, job_folder = _base_job(spec, source, folder)
    file_digests = {}
    runs, seen = [], {}
    for combo in itertools.product(*sets):
        values = {k: v for part in combo for k, v in part.items()}
        job = job_with(base, values, paths, where)
        try:
            JobSpec.model_validate(job)
        except ValidationError as exc:
            raise ServoarmError(_refusal(exc, values, paths, where)) from None
        run = Run(_run_id(job, _inputs_digest(job, job_folder, file_digests)), values)
        if run.id in seen:
            raise ServoarmError(f"{source}: field 'vary': runs {seen[run.id] + 1} and {len(runs) + 1} are the same job "
                                f"({json.dumps(values)}); give each run once")
        seen[run.id] = len(runs)
        runs.append(run)
        if progress is not None:
            progress(len(runs), total)
    flat = [flatten(r.parameters[n], n) for r in runs for n in names]
    columns = {c: _column_kind([f.get(c) for f in flat if c in f]) for c in dict.fromkeys(k for f in flat for k in f)}
    return Sweep(spec.name or Path(source).stem, job_source, job_folder, base, paths, runs, list(spec.plot_values),
                 columns)


def read_sweep(path, progress=None) -> Sweep:
    """Read and check a sweep file (see parse_sweep)."""
    path = Path(path)
    return parse_sweep(read_text_file(path, "sweep"), str(path), path.parent, progress)


# ---------------------------------------------------------------------------------------------
# One run, on a worker
# ---------------------------------------------------------------------------------------------

def summary_values(summary: dict) -> dict:
    """The flat values of a run's summary (servoarm.analysis.summarize): VALUES, in their units."""
    tcp, moves = summary["tcp"], summary["moves"]
    return {"duration_s": summary["duration_s"],
            **{f"{kind}_deviation_{a}_mm": tcp[f"{kind}_deviation_mm"][a] for kind in ("max", "rms") for a in "xyz"},
            **{k: tcp[k] for k in ("max_distance_mm", "max_orientation_deviation_deg",
                                   "rms_orientation_deviation_deg")},
            "peak_start_deviation_mm": max(m["start"]["peak_deviation_mm"] for m in moves),
            "max_overshoot_mm": max(m["end"]["overshoot_mm"] for m in moves),
            # The last move's: moves that run into the next without a dwell have none of their own.
            "final_settling_time_s": moves[-1]["end"]["settling_time_s"] if moves else None,
            **{f"peak_motor_torque{j + 1}_Nm": v for j, v in enumerate(summary["peaks"]["motor_torque_Nm"])},
            "limits_reached": len(summary["limits_reached"])}


def run_one(job: dict, folder: str, source: str) -> dict:
    """Run one job (as a mapping) and return its record (RECORD): status 'ok', 'diverged' (the
    values cover the run up to then) or 'failed' (no values), the error text, the wall time [s]."""
    from ..twin.job import job_from_dict, run_job
    start = time.perf_counter()
    try:
        result = run_job(job_from_dict(job, source, Path(folder)))
        values, error = summary_values(result.summary), result.error
        status = "diverged" if error else "ok"
    except Exception as exc:  # noqa: BLE001 - any failure of a run is recorded, not raised
        values, status = dict.fromkeys(VALUE_NAMES), "failed"
        error = str(exc) if isinstance(exc, ServoarmError) else f"{type(exc).__name__}: {exc}"
    return {"status": status, **values, "error": error, "wall_time_s": time.perf_counter() - start}


# ---------------------------------------------------------------------------------------------
# The dataset: one Parquet file per finished run
# ---------------------------------------------------------------------------------------------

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
            [("run_id", pa.string())] + [(c, _arrow_type(k)) for c, k in sweep.columns.items()]
            + [("status", pa.string())] + [(n, _arrow_type(kinds[n])) for n in VALUE_NAMES]
            + [("error", pa.string()), ("wall_time_s", pa.float64()), ("parameters", pa.string())])

    def path(self, run_id: str) -> Path:
        return self.folder / f"{run_id}.parquet"

    def done(self) -> set[str]:
        """The ids of the runs with a file. A file without Parquet's marks at both ends (emptied,
        or text) is taken as not recorded: the run is done again and replaces it."""
        return {p.stem for p in self.folder.glob("*.parquet") if _parquet_marks(p)}

    def _row(self, run: Run, record: dict) -> dict:
        flat = {k: v for n in self.sweep.fields for k, v in flatten(run.parameters[n], n).items()}
        flat = {c: (v if self.sweep.columns[c] != "string" or v is None else
                    v if isinstance(v, str) else json.dumps(v)) for c, v in flat.items()}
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
                    columns=["run_id", *RECORD])
            except (pa.ArrowException, OSError):
                raise ServoarmError(self._damaged([self.path(r.id) for r in runs])) from None
            rows = {row["run_id"]: row for row in table.to_pylist()}
        return pa.Table.from_pylist([self._row(r, {k: rows[r.id][k] for k in RECORD}) for r in runs],
                                    schema=self.schema)


    def _damaged(self, paths) -> str:
        """The message that names the first run file that pyarrow cannot read."""
        import pyarrow as pa
        import pyarrow.parquet as pq
        for path in paths:
            try:
                pq.read_table(path, columns=["run_id", *RECORD])
            except (pa.ArrowException, OSError):
                break
        return (f"{path}: a damaged run file that cannot be read; delete it, and the same command does that "
                "run again")


def _parquet_marks(path: Path) -> bool:
    """Whether the file begins and ends with Parquet's 'PAR1' (a cheap test for a whole file)."""
    try:
        with open(path, "rb") as f:
            head = f.read(4)
            f.seek(-4, os.SEEK_END)
            return head == b"PAR1" and f.read(4) == b"PAR1"
    except OSError:  # shorter than 4 bytes, or unreadable
        return False


# ---------------------------------------------------------------------------------------------
# Running a sweep
# ---------------------------------------------------------------------------------------------

MAX_WORKERS_PER_CORE = 4


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


# The embedded cluster's housekeeping at a slower pace (event loop tick, system and memory
# monitors) and without the sampling profiler, whose thread interrupts the runs every 10 ms:
# together some 4 % of a core per process when idle, with Dask's defaults.
LOCAL_CLUSTER_CONFIG = {"distributed.admin.tick.interval": "200ms", "distributed.admin.system-monitor.interval": "2s",
                        "distributed.worker.memory.monitor-interval": "1s", "distributed.worker.profile.enabled": False}
MAX_BATCH = 8  # runs per Dask task at most


@contextmanager
def dask_client(scheduler: Optional[str] = None, workers: Optional[int] = None):
    """A Dask client: of the cluster at `scheduler` (an address such as tcp://host:8786), or of an
    embedded local cluster with `workers` processes (default: every core), one thread each."""
    import logging
    import dask
    from distributed import Client, LocalCluster
    if scheduler is not None:
        try:
            client = Client(scheduler)  # timeout: dask's distributed.comm.timeouts.connect
        except (OSError, TimeoutError, ValueError) as exc:
            raise ServoarmError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        with client:
            yield client
        return
    with dask.config.set(LOCAL_CLUSTER_CONFIG), \
            LocalCluster(n_workers=workers or available_cores(), threads_per_worker=1, processes=True,
                         dashboard_address=":0", silence_logs=logging.CRITICAL) as cluster, Client(cluster) as client:
        yield client


def run_batch(runs: list[tuple[str, dict]], folder: str, source: str, topic: Optional[str] = None) -> list:
    """Run (run id, job) pairs one after the other (on a worker); each record is sent as an
    event on `topic` as soon as it is ready, and all come back as [(run id, record)] at the end."""
    records = []
    for run_id, job in runs:
        records.append((run_id, run_one(job, folder, source)))
        if topic is not None:
            from distributed import get_worker
            get_worker().log_event(topic, records[-1])
    return records


def batches(runs: list, workers: int, size: Optional[int] = None) -> list[list]:
    """The runs cut into batches (one Dask task each) of `size`, or by default guided: each a
    half of what is left per worker, at most MAX_BATCH (so that Dask's cost per task, some
    milliseconds, is shared) and down to single runs at the end (so that the workers finish
    together)."""
    out, i = [], 0
    while i < len(runs):
        k = size or max(1, min(MAX_BATCH, (len(runs) - i) // (2 * max(1, workers))))
        out.append(runs[i:i + k])
        i += k
    return out


@dataclass
class Outcome:
    """What a call of run_sweep did: runs of the sweep, recorded before (skipped), recorded now
    (done: ok or diverged; failed), and lost (their worker died too often; retried next time)."""

    total: int
    skipped: int = 0
    done: int = 0
    failed: int = 0
    lost: list = field(default_factory=list)  # (run id, error text)


class _Recorder:
    """Writes each run's record once, whichever comes first: its event or its batch's result."""

    def __init__(self, sweep: Sweep, out, on_record, bar):
        self.store, self.on_record, self.bar = RunStore(out, sweep), on_record, bar
        self.runs = {r.id: r for r in sweep.runs}
        self.written = self.store.done() & set(self.runs)
        self.outcome = Outcome(len(sweep.runs), skipped=len(self.written))

    def todo(self) -> list[Run]:
        return [r for r in self.runs.values() if r.id not in self.written]

    def record(self, run_id: str, record: dict) -> None:
        if run_id in self.written:
            return
        self.store.write(self.runs[run_id], record)
        self.written.add(run_id)
        if record["status"] == "failed":
            self.outcome.failed += 1
        else:
            self.outcome.done += 1
        self.show()
        if self.on_record is not None:
            self.on_record(self.runs[run_id], record)

    def batch_done(self, batch: list[Run], future) -> None:
        try:
            results = future.result()
        except Exception as exc:  # noqa: BLE001 - the cluster lost it (KilledWorker, ...): retried next time
            self.outcome.lost += [(r.id, f"{type(exc).__name__}: {exc}") for r in batch if r.id not in self.written]
            self.show()
            return
        for run_id, record in results:
            self.record(run_id, record)

    def show(self) -> None:
        o = self.outcome
        finished = o.skipped + o.done + o.failed + len(o.lost)
        self.bar.update(finished, f"{o.failed} failed, {len(o.lost)} lost, {o.total - finished} left")


def run_sweep(sweep: Sweep, out, scheduler: Optional[str] = None, workers: Optional[int] = None,
              show_progress: bool = True, on_record=None, batch: Optional[int] = None) -> Outcome:
    """Run the sweep's runs that the folder `out` holds no file of, on Dask (see dask_client),
    `batch` runs per task (default: see batches), and write each run's record the moment it
    arrives. on_record(run, record) is called after each file is written (a hook for tests)."""
    from ..io.progress import ProgressBar
    bar = ProgressBar(len(sweep.runs), f"sweep {sweep.name}", "runs", enabled=show_progress)
    recorder = _Recorder(sweep, out, on_record, bar)
    todo = recorder.todo()
    recorder.show()
    try:
        if todo:
            with dask_client(scheduler, workers) as client:
                _run_on(client, todo, sweep, recorder, batch)
    finally:
        bar.close()
    return recorder.outcome


def _run_on(client, todo: list[Run], sweep: Sweep, recorder: _Recorder, batch: Optional[int]) -> None:
    """Submit the runs in batches and record what comes back (in this thread) until every batch is done."""
    import queue
    import uuid
    arrived = queue.SimpleQueue()  # ("event", (run id, record)) or ("batch", runs, future), from Dask's thread
    topic = f"servoarm-sweep-{uuid.uuid4().hex}"
    client.subscribe_topic(topic, lambda event: arrived.put(("event", event[1])))
    workers = sum(w["nthreads"] for w in client.scheduler_info()["workers"].values())
    folder = str(sweep.folder)
    cut = batches(todo, workers, batch)
    for runs in cut:
        future = client.submit(run_batch, [(r.id, sweep.job(r)) for r in runs], folder, sweep.source, topic,
                               key=f"servoarm-runs-{runs[0].id}-{len(runs)}")
        future.add_done_callback(lambda f, runs=runs: arrived.put(("batch", runs, f)))
    left = len(cut)
    try:
        while left:
            try:
                item = arrived.get(timeout=0.5)  # with a timeout, Ctrl-C gets through
            except queue.Empty:
                continue
            if item[0] == "event":
                recorder.record(*item[1])
            else:
                recorder.batch_done(item[1], item[2])
                left -= 1
    finally:
        client.unsubscribe_topic(topic)


# ---------------------------------------------------------------------------------------------
# Summary table and plots
# ---------------------------------------------------------------------------------------------

def write_summary(sweep: Sweep, out) -> tuple[Any, list[str]]:
    """summary.csv (every recorded run of the sweep, in its order) and the plots; returns the
    table and the names of the files written."""
    from ..io.files import write_table
    out = Path(out)
    table = RunStore(out, sweep).read()
    columns = {name: np.asarray(table.column(name).to_pylist(), dtype=object)
               for name in table.column_names if name != "parameters"}
    write_table(columns, csv_path=out / "summary.csv")
    return table, ["summary.csv"] + plot_sweep(sweep, table, out)


def _numeric(values: list) -> Optional[np.ndarray]:
    """The values as floats (NaN for None), or None if one is no number."""
    if any(v is not None and (isinstance(v, (bool, str)) or not isinstance(v, (int, float))) for v in values):
        return None
    return np.array([np.nan if v is None else v for v in values], float)


def plot_columns(sweep: Sweep, table) -> list[str]:
    """The numeric parameter columns that vary (at most 12)."""
    found = []
    for c, kind in sweep.columns.items():
        if kind in ("int", "float") and len(set(table.column(c).to_pylist())) > 1:
            found.append(c)
    return found[:12]


def plot_sweep(sweep: Sweep, table, out: Path) -> list[str]:
    """One PNG per varied numeric field: each plot value against it, one line per value of
    another varied field with at most 6 values (if there is one). Failed runs are left out."""
    ok = table.filter(np.array([s != "failed" for s in table.column("status").to_pylist()], bool))
    if ok.num_rows == 0:
        return []
    xs = plot_columns(sweep, ok)
    written = []
    for x in xs:
        others = [c for c in sweep.columns if c != x and 1 < len(set(ok.column(c).to_pylist())) <= 6]
        name = f"sweep-{x}.png".replace("/", "_")
        _plot_against(ok, x, others[0] if others else None, sweep, Path(out) / name)
        written.append(name)
    return written


def _plot_against(table, x: str, group: Optional[str], sweep: Sweep, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ..io.files import save_figure
    xv = _numeric(table.column(x).to_pylist())
    groups = table.column(group).to_pylist() if group else [None] * len(xv)
    fig, axes = plt.subplots(len(sweep.plot_values), 1, figsize=(8, 3.2 * len(sweep.plot_values)), sharex=True,
                             constrained_layout=True, squeeze=False)
    for ax, y in zip(axes[:, 0], sweep.plot_values):
        yv = _numeric(table.column(y).to_pylist())
        for g in dict.fromkeys(groups):
            k = np.array([gg == g for gg in groups])
            ax.plot(xv[k], yv[k], "o", ms=3, alpha=0.5, color=f"C{len(ax.lines) // 2 % 10}")
            at, median = _medians(xv[k], yv[k])
            ax.plot(at, median, "-", color=ax.lines[-1].get_color(), label=f"{group} = {g}" if group else "median")
        ax.set_ylabel(_label(y))
        ax.grid(alpha=0.3)
        if group and ax is axes[0, 0]:
            ax.legend(loc="best", fontsize=8, title="lines: medians", framealpha=0.6)
    axes[-1, 0].set_xlabel(x)
    axes[0, 0].set_title(f"sweep {sweep.name}: {table.num_rows} runs against {x}")
    save_figure(fig, path)
    plt.close(fig)


def _medians(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct x (finite, sorted) and the median of the finite y at each."""
    keep = np.isfinite(x) & np.isfinite(y)
    at = np.unique(x[keep])
    return at, np.array([np.median(y[keep][x[keep] == v]) for v in at])


def _label(name: str) -> str:
    """'max_distance_mm' as 'max distance [mm]'."""
    for unit in ("mm", "deg", "Nm", "s"):
        if name.endswith(f"_{unit}"):
            return f"{name.removesuffix(f'_{unit}').replace('_', ' ')} [{unit}]"
    return name.replace("_", " ")


def summary_text(sweep: Sweep, table, limit: int = 10) -> str:
    """The runs as a text table: all if few, else the `limit` with the smallest and the largest
    maximum TCP distance; then the failed runs with their errors."""
    rows = table.to_pylist()
    ok = sorted((r for r in rows if r["status"] != "failed"), key=lambda r: r["max_distance_mm"])
    shown = ok if len(ok) <= 2 * limit else ok[:limit] + [None] + ok[-limit:]
    params = [c for c in sweep.columns if len({r[c] for r in rows}) > 1][:6]  # those that vary here
    head = ["run_id", *params, "status", "max_distance_mm", "max_orientation_deviation_deg", "limits_reached"]
    cells = [[_cell(r[h]) for h in head] if r else ["..."] * len(head) for r in shown]
    width = [max([len(h)] + [len(c[i]) for c in cells]) for i, h in enumerate(head)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, width))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, width)) for row in cells]
    failed = [r for r in rows if r["status"] == "failed"]
    lines += [f"failed {r['run_id']}: {r['parameters']}: {(r['error'] or '-').splitlines()[0]}" for r in failed[:limit]]
    if len(failed) > limit:
        lines.append(f"... and {len(failed) - limit} more failed runs (summary.csv has them all)")
    return "\n".join(lines)


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.5g}"
    return "-" if value is None else str(value)
