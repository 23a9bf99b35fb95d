"""A run's results and the folder that holds them: the summary and its parts as typed records,
the file names, the time series' column names (each with its unit in the name), writing them
(each file under a temporary name and renamed, the summary last) and reading them back.

Every reader of a run (the report, sweeps, the paper, compare, compensation, the command line)
reads these attributes; summary.json is ``RunSummary.to_dict()``. See docs/job-files.md for
the files and their columns.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Optional, Union

import numpy as np

from ..io.errors import ServoarmError

if TYPE_CHECKING:
    from .analysis import Tracks
    from .job import RunResult

SUMMARY_FILE = "summary.json"
TIMESERIES = "timeseries"  # timeseries.parquet (every logged sample), timeseries.csv (see csv_stride)
SETPOINTS = "setpoints"  # setpoints.parquet, setpoints.csv (the plan, every T_Ax)
FIGURES = ("tcp.png", "joints.png")
REPORT_FILE = "report.html"
RESULT_FILES = (
    SUMMARY_FILE,
    f"{TIMESERIES}.parquet",
    f"{TIMESERIES}.csv",
    f"{SETPOINTS}.parquet",
    f"{SETPOINTS}.csv",
    *FIGURES,
    REPORT_FILE,
)

# Per-axis columns of the time series: (quantity, unit); the column of axis j (1..6) is
# f"{quantity}{j}_{unit}" (axis_column).
AXIS_QUANTITIES = (
    ("q_target", "rad"),
    ("qd_target", "rad_s"),
    ("qdd_target", "rad_s2"),
    ("qddd_target", "rad_s3"),
    ("q", "rad"),
    ("qd", "rad_s"),
    ("qdd", "rad_s2"),
    ("qddd", "rad_s3"),
    ("following_error", "rad"),
    ("motor_speed_ref", "rad_s"),
    ("motor_speed", "rad_s"),
    ("torque_command", "Nm"),
    ("motor_torque", "Nm"),
    ("current", "A"),
)
TIME_COLUMN = "t_s"


def axis_column(quantity: str, axis: int, unit: str) -> str:
    """The time series' column of one axis.

    Parameters
    ----------
    quantity : str
        One of AXIS_QUANTITIES' names, e.g. ``"motor_torque"``.
    axis : int
        The axis, 1 to 6.
    unit : str
        Its unit as written in the name, e.g. ``"Nm"``, ``"rad_s"``.

    Returns
    -------
    str
        e.g. ``"motor_torque2_Nm"``.
    """
    return f"{quantity}{axis}_{unit}"


def axis_columns(quantity: str, unit: str) -> list[str]:
    """The six columns of a per-axis quantity (axis_column of axes 1 to 6)."""
    return [axis_column(quantity, j, unit) for j in range(1, 7)]


def tcp_columns(which: str, angle_set: str) -> tuple[list[str], list[str]]:
    """The TCP's position columns [m] and angle columns [rad] of `which` ("target" or "actual")
    in `angle_set`.

    Parameters
    ----------
    which : str
        ``"target"`` or ``"actual"``.
    angle_set : str
        The run's angle set (servoarm.kinematics.poses.ANGLE_SETS).

    Returns
    -------
    (list of str, list of str)
        ``["x_actual_m", ...]`` and ``["a_actual_paper_rad", ...]``.
    """
    return [f"{n}_{which}_m" for n in "xyz"], [f"{n}_{which}_{angle_set}_rad" for n in "abc"]


def timeseries_columns(sim, tr: Tracks, angle_set: str) -> dict[str, np.ndarray]:
    """The run as named columns with units: DH joints (target, actual, their derivatives,
    following error), drive quantities (motor side), saturation bits, target and actual TCP,
    their deviation.

    Parameters
    ----------
    sim : servoarm.drives.simulate.SimulationResult
        The log.
    tr : servoarm.twin.analysis.Tracks
        Target and actual on the log's grid.
    angle_set : str
        The angle set of the TCP's orientation columns.

    Returns
    -------
    dict of str to numpy.ndarray
        One (n,) array per column, in the order of the files.
    """
    from ..kinematics.poses import angles_from_rotation

    values = {
        "q_target": sim.q_ref,
        "qd_target": tr.qd_target,
        "qdd_target": tr.qdd_target,
        "qddd_target": tr.qddd_target,
        "q": sim.q,
        "qd": sim.v,
        "qdd": sim.a,
        "qddd": tr.jerk,
        "following_error": sim.following_error,
        "motor_speed_ref": sim.speed_ref,
        "motor_speed": sim.motor_speed,
        "torque_command": sim.torque_command,
        "motor_torque": sim.motor_torque,
        "current": sim.current,
    }
    cols = {TIME_COLUMN: tr.t}
    for quantity, unit in AXIS_QUANTITIES:
        for j, name in enumerate(axis_columns(quantity, unit)):
            cols[name] = values[quantity][:, j]
    for j in range(6):
        cols[f"saturation{j + 1}"] = sim.saturation[:, j]
    for which, T in (("target", tr.target), ("actual", tr.actual)):
        position, angle = tcp_columns(which, angle_set)
        for i, name in enumerate(position):
            cols[name] = T[:, i, 3]
        angles = angles_from_rotation(T[:, :3, :3], angle_set)
        for i, name in enumerate(angle):
            cols[name] = angles[:, i]
    for i, name in enumerate("xyz"):
        cols[f"d{name}_m"] = tr.deviation[:, i]
    cols["orientation_deviation_rad"] = tr.orientation_deviation
    return cols


# ---------------------------------------------------------------------------------------------
# The summary and its parts
# ---------------------------------------------------------------------------------------------


class _Record:
    """to_dict() and from_dict() for the frozen dataclasses below: the JSON keys are the field
    names, in their order."""

    def to_dict(self) -> dict:
        """The record as JSON-ready nested dicts and lists (keys = field names)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict):
        """The record from its to_dict() form (as read from JSON); a missing key is a KeyError."""
        return _build(cls, data)


def _build(kind, value):
    """`value` (from JSON) as an instance of the type `kind`: dataclasses (_Record) field by
    field, lists item by item, Optional as None or its type; anything else as it is."""
    if value is None:
        return None
    origin = typing.get_origin(kind)
    if origin is Union:
        return _build(next(a for a in typing.get_args(kind) if a is not type(None)), value)
    if origin is list:
        (item,) = typing.get_args(kind)
        return [_build(item, v) for v in value]
    if dataclasses.is_dataclass(kind):
        hints = typing.get_type_hints(kind)
        return kind(
            **{
                f.name: _build(hints[f.name], value[f.name])
                for f in dataclasses.fields(kind)
                if f.name in value or f.default is dataclasses.MISSING
            }
        )
    return value


@dataclass(frozen=True)
class XYZ(_Record):
    """One value per base axis (x, y, z), in the unit its field names."""

    x: float
    y: float
    z: float

    def __iter__(self):
        return iter((self.x, self.y, self.z))


@dataclass(frozen=True)
class TcpDeviation(_Record):
    """The actual TCP against the target at equal times: largest and RMS deviation per base
    axis [mm], the largest distance [mm], the largest and RMS orientation angle [deg]."""

    max_deviation_mm: XYZ
    rms_deviation_mm: XYZ
    max_distance_mm: float
    max_orientation_deviation_deg: float
    rms_orientation_deviation_deg: float


@dataclass(frozen=True)
class MoveStart(_Record):
    """The start of a move: the actual TCP's delay behind the target [s] (None if one of them
    does not move), its largest deviation while the target speeds up [mm], the time until the
    joint speeds follow their targets [s] (None if they do not within the first half)."""

    delay_s: Optional[float]
    peak_deviation_mm: float
    settling_time_s: Optional[float]


@dataclass(frozen=True)
class MoveEnd(_Record):
    """The end of a move: the TCP's overshoot along its last direction [mm], the time until it
    stays within the settle band [s] (None if it does not before the next move), each joint's
    overshoot beyond its end angle [rad]."""

    overshoot_mm: float
    settling_time_s: Optional[float]
    joint_overshoot_rad: list[float]


@dataclass(frozen=True)
class MoveTransients(_Record):
    """One move (numbered from 1): when it starts and its target stops [s], each joint's speed
    overshoot (a fraction; None for a joint that does not move), its start and end."""

    move: int
    start_s: float
    end_s: float
    joint_speed_overshoot: list[Optional[float]]
    start: MoveStart
    end: MoveEnd


@dataclass(frozen=True)
class TargetActual(_Record):
    """A peak per axis of the plan (target) and of the run (actual)."""

    target: list[float]
    actual: list[float]


@dataclass(frozen=True)
class Peaks(_Record):
    """Largest absolute values per axis: joint speed [rad/s], acceleration [rad/s^2], jerk
    [rad/s^3] (target and actual), motor torque [Nm], current [A]."""

    joint_speed_rad_s: TargetActual
    joint_acceleration_rad_s2: TargetActual
    joint_jerk_rad_s3: TargetActual
    motor_torque_Nm: list[float]
    current_A: list[float]


@dataclass(frozen=True)
class LimitReached(_Record):
    """A limit that an axis (1..6) reached: which, the first time [s], for how many log samples."""

    limit: str
    axis: int
    first_time_s: float
    samples: int

    def describe(self) -> str:
        """The limit as one line of text (the summary's warnings)."""
        return (
            f"axis {self.axis} reached its {self.limit} at t = {self.first_time_s:.4f} s ({self.samples} log samples)"
        )


@dataclass(frozen=True)
class LoadDeviation(_Record):
    """How far the process wrench moves the actual TCP [mm]: largest and RMS distance, largest
    per base axis and at the end (loaded less unloaded)."""

    max: float
    rms: float
    max_xyz: list[float]
    final_xyz: list[float]


@dataclass(frozen=True)
class ProcessWrenchEffect(_Record):
    """The task's process wrench: its frame, peak force [N] and moment [Nm], how its effect was
    found and the TCP deviation it causes."""

    frame: str
    peak_force_N: float
    peak_moment_Nm: float
    method: str
    deviation_by_load_mm: LoadDeviation


@dataclass(frozen=True)
class ControllerSummary(_Record):
    """The controllers of a run: the tuning preset, and each axis's parameters as
    servoarm.drives.tuning.AxisTuning.to_dict() gives them."""

    preset: str
    axes: list[dict]


@dataclass(frozen=True)
class RunSummary(_Record):
    """The summary of one run (summary.json).

    The job's and robot's names, the robot file and its SHA-256 (None for a robot built in
    Python), the angle set, the controllers, the simulation options (the job's simulation
    section), the error of a diverged run (None), the simulated duration [s], the log's samples
    and interval [s], the TCP deviation, each move's transients, the settle band [m], the peaks,
    every limit reached (and as text, the warnings), the planner's events, and the process
    wrench's effect (only for a task with a wrench; not in the JSON otherwise).
    """

    job: str
    robot: str
    robot_file: Optional[str]
    robot_file_sha256: Optional[str]
    angle_set: str
    controller: ControllerSummary
    simulation: dict
    error: Optional[str]
    duration_s: float
    log_samples: int
    log_interval_s: Optional[float]
    tcp: TcpDeviation
    moves: list[MoveTransients]
    settle_band_m: float
    peaks: Peaks
    limits_reached: list[LimitReached]
    warnings: list[str]
    plan_events: list[str]
    process_wrench: Optional[ProcessWrenchEffect] = None

    def to_dict(self) -> dict:
        """summary.json's content (process_wrench only where the task has a wrench)."""
        data = super().to_dict()
        if self.process_wrench is None:
            del data["process_wrench"]
        return data


# ---------------------------------------------------------------------------------------------
# Writing and reading the folder
# ---------------------------------------------------------------------------------------------


def csv_stride(log_interval: Optional[float], position_period: float, rate: str) -> int:
    """Every how many logged samples timeseries.csv takes one.

    Parameters
    ----------
    log_interval : float or None
        The log's interval [s] (None for a log of one sample).
    position_period : float
        The position loop's sample time T_Ax [s].
    rate : str
        ``"position"``: about one row per T_Ax (the nearest whole number of log intervals, at
        least 1); ``"log"``: every logged sample.

    Returns
    -------
    int
        The stride, at least 1.
    """
    if rate == "log" or not log_interval:
        return 1
    return max(1, round(position_period / log_interval))


def write_results(
    result: RunResult, out, title: str = "", extra_sections=(), summary_name: str = SUMMARY_FILE, figures=None
) -> list[str]:
    """Write a run's files into `out`, each atomically, and return their names.

    The files of an earlier run in `out` are removed first and the summary is written last, so
    a folder with a summary holds one whole run. timeseries.parquet holds every logged sample;
    timeseries.csv those the job's ``output.csv_rate`` keeps (csv_stride).

    Parameters
    ----------
    result : servoarm.twin.job.RunResult
        The run.
    out : str or pathlib.Path
        The folder (created if needed).
    title : str
        The report's and figures' title (default: the job's name).
    extra_sections : sequence of (str, str)
        (heading, already escaped HTML) placed before the run in the report.
    summary_name : str
        The summary's file name (``servoarm paper`` writes the run's as run-summary.json).
    figures : servoarm.io.figure_worker.FigureWorker, optional
        A worker started before the run, which draws the PNG figures while the other files are
        written (default: they are drawn here, first).

    Returns
    -------
    list of str
        The names of the files written, the summary last.
    """
    from ..io.files import json_text, output_folder, remove_files, spare_inputs, write_table, write_text_atomically
    from ..motion.task import plan_columns

    out = output_folder(out)
    job, spec = result.job, result.job.spec.output
    spare_inputs(out, RESULT_FILES + (summary_name,), job.input_files())
    remove_files(out, RESULT_FILES + (summary_name,))
    written = []
    title = title or job.name
    if spec.plots:
        from ..io.figures import run_lines, save_run_figures

        if figures is not None:
            figures.submit(run_lines(result), out, title)  # it draws while the files below are written
        else:
            written += save_run_figures(run_lines(result), out, title)
    columns = timeseries_columns(result.sim, result.tracks, job.angle_set)
    stride = csv_stride(
        result.summary.log_interval_s, job.robot.require_dynamics().sample_times.position, spec.csv_rate
    )
    setpoints = plan_columns(result.plan, job.robot, job.angle_set)
    for stem, cols, every in ((TIMESERIES, columns, stride), (SETPOINTS, setpoints, 1)):
        paths = {fmt: out / f"{stem}.{fmt}" for fmt in spec.formats}
        if "parquet" in paths:
            write_table(cols, parquet_path=paths["parquet"])
        if "csv" in paths:
            write_table({k: v[::every] for k, v in cols.items()}, csv_path=paths["csv"])
        written += [p.name for p in paths.values()]
    if spec.report:
        from ..io.report import write_run_report

        write_run_report(result, out / REPORT_FILE, title, extra_sections)
        written.append(REPORT_FILE)
    if spec.plots and figures is not None:
        written += figures.finish()
    write_text_atomically(out / summary_name, json_text(result.summary.to_dict()))
    return written + [summary_name]


@dataclass(frozen=True)
class ResultFolder:
    """A result folder read back: its summary, and its time series' columns (from
    timeseries.parquet, else timeseries.csv) as (n,) arrays by name."""

    folder: Path
    summary: RunSummary
    columns: dict[str, np.ndarray]

    @property
    def t(self) -> np.ndarray:
        """The log's times (n,) [s]."""
        return self.columns[TIME_COLUMN]

    def axes(self, quantity: str, unit: str) -> np.ndarray:
        """A per-axis quantity (n, 6), e.g. axes("q", "rad") for the actual DH joints."""
        return np.stack([self.columns[c] for c in axis_columns(quantity, unit)], axis=1)

    def tcp(self, which: str = "actual") -> tuple[np.ndarray, np.ndarray]:
        """The TCP's positions (n, 3) [m] and angles (n, 3) [rad, in the run's angle set]."""
        position, angle = tcp_columns(which, self.summary.angle_set)
        return (
            np.stack([self.columns[c] for c in position], axis=1),
            np.stack([self.columns[c] for c in angle], axis=1),
        )


def read_results(folder) -> ResultFolder:
    """Read a `servoarm run` result folder back.

    Parameters
    ----------
    folder : str or pathlib.Path
        The folder (summary.json and timeseries.parquet or timeseries.csv).

    Returns
    -------
    ResultFolder

    Raises
    ------
    ServoarmError
        If the folder has no readable summary or time series.
    """
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    folder = Path(folder)
    try:
        summary = RunSummary.from_dict(json.loads((folder / SUMMARY_FILE).read_text(encoding="utf-8")))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ServoarmError(f"{folder}: not a servoarm result folder ({SUMMARY_FILE}: {exc})") from None
    try:
        if (folder / f"{TIMESERIES}.parquet").exists():
            table = pq.read_table(folder / f"{TIMESERIES}.parquet")
        else:
            table = pacsv.read_csv(folder / f"{TIMESERIES}.csv")
        cols = {name: table.column(name).to_numpy() for name in table.column_names}
    except (OSError, KeyError, ValueError) as exc:
        raise ServoarmError(f"{folder}: the time series of the run cannot be read ({exc})") from None
    return ResultFolder(folder, summary, cols)
