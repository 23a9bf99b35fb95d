"""A loaded sweep: its base job and its runs (each a job with the run's values in place, named by
a hash of that job and its input files), checked up front so that no run fails on a field."""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from pydantic import ValidationError

from ..io.errors import ServoarmError
from ..io.yamlfiles import describe_error, load_yaml, read_text_file, validate_mapping, validate_yaml, yaml_line_numbers
from .sweep_spec import FORMAT, MAX_RUNS, SweepSpec, block_values, flatten, parse_path, place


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
        self.blocks = {
            name: (i, kind)
            for i, b in enumerate(spec.vary)
            for kind in ("grid", "zip", "random")
            if getattr(b, kind) is not None
            for name in (getattr(b, kind) if kind != "random" else b.random.fields)
        }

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
        if paths[b][: len(paths[a])] == paths[a]:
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
        name = next((n for n, p in paths.items() if p[: len(loc)] == loc or loc[: len(p)] == p), None)
        why = describe_error(e, "the job", {}).removeprefix("the job: ")
        if name is None:
            lines.append(f"the job with {json.dumps(values)}: {why}")
        else:
            lines.append(f"{where(name)} = {json.dumps(values[name])}: the job refuses it: {why}")
    return "\n".join(lines)


def parse_sweep(text: str, source: str, folder: Path, progress=None) -> Sweep:
    """A sweep from its YAML text; every run's job is checked against the job schema here, so
    that a bad field path or value is refused before any run.

    Parameters
    ----------
    text : str
        The sweep file's text.
    source : str
        Its name in messages (the file's path).
    folder : pathlib.Path
        The folder its relative job file is in.
    progress : callable, optional
        progress(checked, total), called as the runs are checked (a million take minutes).

    Returns
    -------
    Sweep

    Raises
    ------
    ServoarmError
        Naming the file, line and field of the first mistake.
    """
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
            raise ServoarmError(
                f"{source}: field 'vary': runs {seen[run.id] + 1} and {len(runs) + 1} are the same job "
                f"({json.dumps(values)}); give each run once"
            )
        seen[run.id] = len(runs)
        runs.append(run)
        if progress is not None:
            progress(len(runs), total)
    flat = [flatten(r.parameters[n], n) for r in runs for n in names]
    columns = {c: _column_kind([f.get(c) for f in flat if c in f]) for c in dict.fromkeys(k for f in flat for k in f)}
    return Sweep(
        spec.name or Path(source).stem, job_source, job_folder, base, paths, runs, list(spec.plot_values), columns
    )


def read_sweep(path, progress=None) -> Sweep:
    """Read and check a sweep file.

    Parameters
    ----------
    path : str or pathlib.Path
        The sweep file (YAML, docs/sweep-files.md).
    progress : callable, optional
        As for parse_sweep.

    Returns
    -------
    Sweep
    """
    path = Path(path)
    return parse_sweep(read_text_file(path, "sweep"), str(path), path.parent, progress)
