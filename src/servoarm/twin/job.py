"""Jobs: a robot, its controllers, a task and the simulation options in one YAML file, run
through the whole chain (setpoints -> IK -> cascades -> multi-body model -> FK); a run's summary
and files are servoarm.twin.results'.

    format: servoarm-job/1
    robot: comau-nj130                     # bundled name or robot file (relative to the job)
    task_file: lin.yaml                    # or `task:` with a task file's fields inline
    controller: {preset: consistent}
    simulation: {velocity_feedforward: 1, torque_feedforward: 1, settle_time: 0.5}

See docs/job-files.md for every field. Units: SI and radians.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal, Optional

import numpy as np
from pydantic import Field, FiniteFloat, model_validator

from . import analysis
from ..io.errors import ServoarmError
from ..model.robot import Robot
from ..io.yamlfiles import read_spec, validate_mapping
from ..io.schema import NonNegative, Positive, Strict, Text
from ..model.robotfile import BodySpec
from ..drives.simulate import SimulationDiverged, SimulationOptions, SimulationResult, simulate
from ..motion.process import process_wrench
from ..motion.task import Task, TaskBody, Values6, read_task
from .results import ControllerSummary, LoadDeviation, ProcessWrenchEffect, RunSummary
from ..drives.tuning import AxisTuning, tune_robot

if TYPE_CHECKING:
    from ..motion.plan import Plan

FORMAT = "servoarm-job/1"
_DEFAULT = SimulationOptions()
Fraction = Annotated[FiniteFloat, Field(ge=0, le=1)]


class AxisGainsSpec(Strict):
    """Controller parameters of one axis that replace the tuned ones (SI: 1/s, Nm s/rad, s)."""

    K_v: Optional[Positive] = None
    K_P: Optional[Positive] = None
    T_n: Optional[Positive] = None
    T_Gn: Optional[NonNegative] = None


class ControllerSpec(Strict):
    preset: Literal["paper", "consistent"] = "consistent"
    damping: Optional[Annotated[FiniteFloat, Field(ge=1e-3, le=1e3)]] = None
    speed_rule: Literal["symmetrical", "magnitude"] = "symmetrical"
    tuned_at: Optional[Values6] = None
    axes: Optional[Annotated[list[Optional[AxisGainsSpec]], Field(min_length=6, max_length=6)]] = None


class SimulationSpec(Strict):
    """servoarm.drives.simulate.SimulationOptions as a file section; settle_time defaults to 0.5 s here."""

    integrator: Literal["euler", "rk4"] = _DEFAULT.integrator
    substeps: Annotated[int, Field(ge=1, le=1000)] = _DEFAULT.substeps
    log_every: Annotated[int, Field(ge=1, le=100_000)] = _DEFAULT.log_every
    settle_time: Annotated[FiniteFloat, Field(ge=0, le=3600)] = 0.5
    start_from_holding: bool = _DEFAULT.start_from_holding
    current_model: Literal["equivalent", "explicit"] = _DEFAULT.current_model
    velocity_feedforward: Fraction = _DEFAULT.velocity_feedforward
    torque_feedforward: Fraction = _DEFAULT.torque_feedforward
    speed_feedforward_lead: Optional[Annotated[FiniteFloat, Field(ge=0, le=1)]] = None
    torque_feedforward_lead: Optional[Annotated[FiniteFloat, Field(ge=0, le=1)]] = None
    fine_interpolation: bool = _DEFAULT.fine_interpolation


class AnalysisSpec(Strict):
    settle_band: Annotated[FiniteFloat, Field(gt=0, le=1)] = 5e-5  # m: "settled" = TCP this near its end point


class OutputSpec(Strict):
    formats: Annotated[list[Literal["parquet", "csv"]], Field(min_length=1)] = Field(
        default_factory=lambda: ["parquet", "csv"]
    )
    # timeseries.csv every position-loop cycle T_Ax (default) or every logged sample; the
    # Parquet file always holds every logged sample.
    csv_rate: Literal["position", "log"] = "position"
    plots: bool = True
    report: bool = True
    animation_frames: Annotated[int, Field(ge=2, le=2000)] = 120


class JobSpec(Strict):
    format: Literal["servoarm-job/1"]
    name: Text = ""
    robot: Annotated[str, Field(min_length=1)]
    task: Optional[TaskBody] = None
    task_file: Optional[str] = None
    payload: Optional[BodySpec] = None
    controller: ControllerSpec = Field(default_factory=ControllerSpec)
    simulation: SimulationSpec = Field(default_factory=SimulationSpec)
    analysis: AnalysisSpec = Field(default_factory=AnalysisSpec)
    output: OutputSpec = Field(default_factory=OutputSpec)

    @model_validator(mode="after")
    def _one_task(self):
        if (self.task is None) == (self.task_file is None):
            raise ValueError("give either 'task' (a task's fields inline) or 'task_file' (a task file)")
        return self


def _load_robot(name: str, folder: Path, source: str) -> Robot:
    """A bundled robot, or a robot file relative to the job's folder."""
    from ..model.robot import bundled_robot_files

    bundled = bundled_robot_files()
    if name in bundled:
        robot = Robot.from_file(bundled[name])
    elif (folder / name).is_file():
        robot = Robot.from_file(folder / name)
    else:
        raise ServoarmError(
            f"{source}: field 'robot' = {name!r}: neither a bundled robot "
            f"({', '.join(sorted(bundled))}) nor a robot file in {folder}"
        )
    if robot.dynamics is None:
        raise ServoarmError(f"{source}: field 'robot': {robot.name} has no dynamics block, which a job needs")
    return robot


def _apply_gains(tuning: list[AxisTuning], axes, source: str) -> list[AxisTuning]:
    out = []
    for j, (t, given) in enumerate(zip(tuning, axes or [None] * 6)):
        if given is None:
            out.append(t)
            continue
        changes = {k: v for k, v in given.model_dump().items() if v is not None}
        rules = dict(t.rules, **{k: f"given in {source}, controller.axes[{j}]" for k in changes})
        out.append(dataclasses.replace(t, **changes, rules=rules))
    return out


class Job:
    """A loaded job: robot (with the job's payload), controllers, task and simulation options."""

    def __init__(self, spec: JobSpec, source: str = "<job>", folder: Path = Path("."), robot: Robot | None = None):
        """robot: an already loaded robot to use instead of loading spec.robot; the job's robot
        is a copy of it with the job's payload (the one given stays as it is)."""
        from ..model.dynamics import BodyInertia

        self.spec, self.source, self.name = spec, source, spec.name or Path(source).stem
        self.folder = Path(folder)  # where its relative robot and task files are
        robot = robot if robot is not None else _load_robot(spec.robot, folder, source)
        # The job's payload, else the robot file's (a robot given may carry another job's).
        payload = spec.payload if spec.payload is not None else robot.require_dynamics().spec.payload
        self.robot = robot.with_payload(None if payload is None else BodyInertia.from_spec(payload))
        if spec.task is not None:
            self.task = Task(spec.task, self.robot, f"{source}: task", folder)
        else:
            self.task = read_task(folder / spec.task_file, self.robot)
        c = spec.controller
        at = None if c.tuned_at is None else np.asarray(c.tuned_at, float)
        self.controllers = _apply_gains(tune_robot(self.robot, c.preset, c.damping, c.speed_rule, at), c.axes, source)
        self.options = SimulationOptions(**spec.simulation.model_dump())

    def input_files(self) -> list[Path]:
        """The files the job reads: its own, the robot's, the task's and the task's CSVs."""
        files = [Path(self.source), Path(self.robot.source), *self.task.files]
        if self.spec.task_file is not None:
            files.append(self.folder / self.spec.task_file)
        return [f for f in files if f.is_file()]

    @property
    def angle_set(self) -> str:
        return self.task.spec.angle_set

    def plan(self):
        """The task's setpoints every T_Ax (a servoarm.motion.plan.Plan)."""
        from ..motion.planner import Planner

        spec = self.task.spec
        return Planner(self.robot, self.task.limits, spec.profile, spec.on_joint_limit).plan(
            self.task.moves, self.task.start
        )


def job_from_dict(data: dict, source: str = "<job>", folder: Path = Path(".")) -> Job:
    """A job from its fields as a mapping (as read from YAML)."""
    return Job(validate_mapping(JobSpec, data, source), source, folder)


def read_job(path) -> Job:
    """Read a job file (``format: servoarm-job/1``).

    Parameters
    ----------
    path : str or pathlib.Path
        The job file; the files it names are taken relative to its folder.

    Returns
    -------
    Job
        The validated job.

    Raises
    ------
    servoarm.io.errors.ServoarmError
        The file is missing, not a job file, or a field is outside what is allowed (named).
    """
    path = Path(path)
    spec = read_spec(path, JobSpec, "job", FORMAT)
    return Job(spec, str(path), path.parent)


@dataclass
class RunResult:
    """One run: the job, its plan, the simulation log, target and actual TCP, and the summary.
    `error` is set (and the log ends early) if the simulation diverged."""

    job: Job
    plan: Plan
    sim: SimulationResult
    tracks: analysis.Tracks
    summary: RunSummary
    error: Optional[str] = None


def _finite_rows(sim):
    """The log of a diverged run up to its last finite sample."""
    arrays = {
        f.name: getattr(sim, f.name)
        for f in dataclasses.fields(sim)
        if isinstance(getattr(sim, f.name), np.ndarray) and f.name != "t"
    }  # the (n, 6) channels
    finite = np.all([np.isfinite(a).all(axis=1) for a in arrays.values()], axis=0)
    n = int(np.argmin(finite)) if not finite.all() else len(finite)
    return dataclasses.replace(sim, t=sim.t[:n], **{k: a[:n] for k, a in arrays.items()})


def _robot_file(robot: Robot) -> dict:
    """Where the robot came from, and its file's hash (None for a robot built in Python), so
    that `servoarm compare` can map controller joints with the very same file (RunSummary's
    robot_file and robot_file_sha256)."""
    path = Path(robot.source)
    if not path.is_file():
        return {"robot_file": None, "robot_file_sha256": None}
    return {"robot_file": str(path.resolve()), "robot_file_sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


def run_job(job: Job, progress=None) -> RunResult:
    """Plan, simulate and analyse a job.

    Parameters
    ----------
    job : Job
        The job; the robot passed to it is not changed (the run uses a copy with the job's
        payload).
    progress : callable, optional
        progress(stage, simulated_s, total_s), called while it simulates and once when it
        analyses.

    Returns
    -------
    RunResult
        The plan, the simulation log, target and actual TCP, and the summary.
    """
    return run_plan(job, job.plan(), progress)


def run_plan(job: Job, plan, progress=None, wrench=None) -> RunResult:
    """Simulate and analyse `plan` (a servoarm.motion.plan.Plan of job's robot) with the
    job's robot, controllers and options, as run_job does with the job's own plan; wrench: a
    process wrench (N, 6) on the plan's grid (servoarm.drives.simulate.simulate) instead of the
    task's own."""
    total = float(plan.t[-1]) + job.options.settle_time
    error = None
    wrench_spec = job.task.spec.wrench
    from_task = wrench is None and wrench_spec is not None
    if from_task:
        wrench = process_wrench(wrench_spec, plan, job.task.folder, f"{job.task.source}: wrench")
    try:
        sim = simulate(
            job.robot,
            job.controllers,
            plan.q,
            job.options,
            v_targets=plan.qd,
            a_targets=plan.qdd,
            progress=(lambda t: progress("simulating", t, total)) if progress else None,
            wrench=wrench,
        )
    except SimulationDiverged as exc:
        sim, error = _finite_rows(exc.result), str(exc)
    if len(sim.t) == 0:
        raise ServoarmError(error or "the simulation logged nothing")
    if progress:
        progress("analysing", total, total)
    tr = analysis.tracks(job.robot, plan, sim)
    controller = ControllerSummary(job.spec.controller.preset, [t.to_dict() for t in job.controllers])
    summary = analysis.summarize(
        job.robot,
        plan,
        sim,
        tr,
        job.spec.analysis.settle_band,
        job=job.name,
        robot=job.robot.name,
        **_robot_file(job.robot),
        angle_set=job.angle_set,
        controller=controller,
        simulation=job.spec.simulation.model_dump(),
        error=error,
    )
    if from_task and error is None:
        summary = dataclasses.replace(summary, process_wrench=_load_deviation(job, plan, tr, wrench))
    return RunResult(job, plan, sim, tr, summary, error)


def _load_deviation(job: Job, plan, loaded: analysis.Tracks, wrench: np.ndarray) -> ProcessWrenchEffect:
    """What the process wrench does to the TCP: the run again without it, and the difference of
    the two actual TCP paths at equal times (loaded less unloaded)."""
    free = analysis.tracks(
        job.robot,
        plan,
        simulate(job.robot, job.controllers, plan.q, job.options, v_targets=plan.qd, a_targets=plan.qdd),
    )
    shift = loaded.actual[:, :3, 3] - free.actual[:, :3, 3]
    distance = np.linalg.norm(shift, axis=1)
    return ProcessWrenchEffect(
        job.task.spec.wrench.frame,
        float(np.linalg.norm(wrench[:, :3], axis=1).max()),
        float(np.linalg.norm(wrench[:, 3:], axis=1).max()),
        "the run repeated without the wrench; the difference of the actual TCP at equal times",
        LoadDeviation(
            float(distance.max() * 1e3),
            float(np.sqrt(np.mean(distance**2)) * 1e3),
            (np.abs(shift).max(axis=0) * 1e3).tolist(),
            (shift[-1] * 1e3).tolist(),
        ),
    )
