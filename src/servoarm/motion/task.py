"""Task files: a start, Cartesian limits and a list of moves, in YAML; and paths as CSV.

A task states its units (``units: {length: m|mm, angle: rad|deg}``, time in s) and the angle
set of its poses (``angle_set: paper|kuka|zyz``); poses are [x, y, z, a, b, c]. Joint values
are DH angles unless ``start.joints_are: controller``. See docs/task-files.md.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import Field, FiniteFloat, model_validator

from ..io.csvfiles import ANGLE, LENGTH, TIME, increasing_times, read_unit_csv
from ..io.errors import ServoarmError
from ..kinematics.poses import ANGLE_SETS, Pose, matrices_from_xyzabc
from ..model.robot import BRANCH_FLAGS, Robot
from ..io.yamlfiles import read_spec
from ..io.schema import NonNegative, Positive, Strict
from ..model.robotfile import UnitsSpec
from .process import WrenchSpec
from .moves import CartesianLimits, Circ, JointPath, Lin, PathMove, Ptp
from .profiles import PROFILE_LIMITS

FORMAT = "servoarm-task/1"
Values6 = Annotated[list[FiniteFloat], Field(min_length=6, max_length=6)]
Values3 = Annotated[list[FiniteFloat], Field(min_length=3, max_length=3)]


class StartSpec(Strict):
    joints: Optional[Values6] = None
    joints_are: Literal["dh", "controller"] = "dh"
    pose: Optional[Values6] = None
    config: Optional[Annotated[list[Literal[-1, 1]], Field(min_length=3, max_length=3)]] = None

    @model_validator(mode="after")
    def _one(self):
        if (self.joints is None) == (self.pose is None):
            raise ValueError("give either 'joints' or 'pose' with 'config' [ARM, ELBOW, FLIP]")
        if self.pose is not None and self.config is None:
            raise ValueError("a start 'pose' needs its 'config' [ARM, ELBOW, FLIP] (each -1 or 1)")
        return self


class LimitsSpec(Strict):
    """Cartesian limits, in the task's length and angle units per second. Those left out take
    servoarm's defaults (CartesianLimits: 0.5 m/s, 2 m/s^2, 20 m/s^3, 1 rad/s), whatever the units."""

    path_speed: Optional[Positive] = None
    path_acceleration: Optional[Positive] = None
    path_jerk: Optional[Positive] = None
    orientation_speed: Optional[Positive] = None


class MoveSpec(Strict):
    type: Literal["ptp", "lin", "circ", "path", "joints"]
    to: Optional[Values6] = None
    joints: Optional[Values6] = None
    via: Optional[Values3] = None
    csv: Optional[str] = None
    speed: Optional[Positive] = None
    speed_factor: Annotated[FiniteFloat, Field(gt=0, le=1)] = 1.0
    dwell: NonNegative = 0.0
    blend: NonNegative = 0.0
    joints_are: Optional[Literal["dh", "controller"]] = None

    @model_validator(mode="after")
    def _fields_of_the_type(self):
        needs = {"lin": ("to",), "circ": ("to", "via"), "path": ("csv",), "ptp": (), "joints": ("csv",)}[self.type]
        for name in needs:
            if getattr(self, name) is None:
                raise ValueError(f"a '{self.type}' move needs '{name}'")
        allowed = {
            "lin": {"to", "speed"},
            "circ": {"to", "via", "speed"},
            "path": {"csv", "speed"},
            "ptp": {"to", "joints", "speed_factor"},
            "joints": {"csv"},
        }[self.type]
        for name in ("to", "joints", "via", "csv", "speed"):
            if getattr(self, name) is not None and name not in allowed:
                raise ValueError(f"'{name}' does not belong to a '{self.type}' move")
        if self.type == "ptp" and (self.to is None) == (self.joints is None):
            raise ValueError("a 'ptp' move needs either 'to' (a pose) or 'joints'")
        if self.speed_factor != 1.0 and self.type != "ptp":
            raise ValueError("'speed_factor' belongs to 'ptp' moves")
        if self.joints_are is not None and self.type != "joints":
            raise ValueError("'joints_are' belongs to 'joints' moves (the angles of their CSV)")
        if self.blend != 0.0 and self.type != "lin":
            raise ValueError("'blend' (an approximation radius) belongs to 'lin' moves")
        return self


class TaskBody(Strict):
    """A task's fields; a task file adds 'format', a job may hold the body inline."""

    robot: Optional[str] = None
    units: UnitsSpec = Field(default_factory=UnitsSpec)
    angle_set: Literal["paper", "kuka", "zyz"]
    start: StartSpec
    limits: LimitsSpec = Field(default_factory=LimitsSpec)
    profile: Literal["ruckig", "trapezoid", "quintic"] = "ruckig"
    on_joint_limit: Literal["slow", "refuse"] = "slow"
    moves: Annotated[list[MoveSpec], Field(min_length=1)]
    wrench: Optional[WrenchSpec] = None  # a process wrench on the TCP (servoarm.motion.process)


class TaskSpec(TaskBody):
    format: Literal["servoarm-task/1"]


class Task:
    """A loaded task in SI units: start joints (DH, rad), limits, profile and moves."""

    def __init__(self, spec: TaskBody, robot: Robot, source: str = "<task>", folder: Path = Path(".")):
        self.spec, self.source, self.folder = spec, source, folder
        if spec.robot is not None and spec.robot != robot.name:
            raise ServoarmError(f"{source}: field 'robot' = {spec.robot!r}, but the robot given is {robot.name!r}")
        length = 1e-3 if spec.units.length == "mm" else 1.0
        angle = np.pi / 180 if spec.units.angle == "deg" else 1.0

        def pose(values):
            v = np.asarray(values, float)
            return Pose.from_xyzabc(np.r_[v[:3] * length, v[3:] * angle], spec.angle_set)

        st = spec.start
        if st.joints is not None:
            q = np.asarray(st.joints, float) * angle
            self.start = robot.dh_from_controller(q) if st.joints_are == "controller" else q
        else:
            result = robot.ik(pose(st.pose))
            found = result.select(*st.config).solutions
            if not found:
                raise ServoarmError(
                    f"{source}: field 'start': the pose has no IK solution in the configuration "
                    f"{st.config} inside the joint limits ({result.reach})"
                )
            self.start = found[0].joints
        lim, default = spec.limits, CartesianLimits()
        _check_limit_range(lim, length, angle, spec.units, source)
        self.limits = CartesianLimits(
            default.speed if lim.path_speed is None else lim.path_speed * length,
            default.acceleration if lim.path_acceleration is None else lim.path_acceleration * length,
            default.jerk if lim.path_jerk is None else lim.path_jerk * length,
            default.orientation_speed if lim.orientation_speed is None else lim.orientation_speed * angle,
        )
        self.files = [folder / m.csv for m in spec.moves if m.csv is not None]  # the CSVs the task reads
        self.moves = []
        for i, m in enumerate(spec.moves):
            speed = None if m.speed is None else m.speed * length
            if m.type == "lin":
                self.moves.append(Lin(pose(m.to), speed, m.dwell, m.blend * length))
            elif m.type == "circ":
                self.moves.append(Circ(np.asarray(m.via, float) * length, pose(m.to), speed, m.dwell))
            elif m.type == "ptp":
                joints = None if m.joints is None else np.asarray(m.joints, float) * angle
                self.moves.append(Ptp(pose(m.to) if m.to is not None else None, joints, m.speed_factor, m.dwell))
            elif m.type == "joints":
                joints, reference = read_joints_csv(folder / m.csv, robot, m.joints_are or "dh")
                self.moves.append(JointPath(joints, reference, m.dwell))
            else:
                poses, times = read_path_csv(folder / m.csv, spec.angle_set, f"{source}: moves[{i}].csv")
                self.moves.append(PathMove(poses, times, speed, m.dwell))


def _check_limit_range(limits: LimitsSpec, length: float, angle: float, units, source: str) -> None:
    """Each Cartesian limit given, in SI, within the range of the profiles; the message names
    the field and its value in the task's units."""
    low, high = PROFILE_LIMITS
    for name, factor, unit in (
        ("path_speed", length, "/s"),
        ("path_acceleration", length, "/s^2"),
        ("path_jerk", length, "/s^3"),
        ("orientation_speed", angle, "/s"),
    ):
        value = getattr(limits, name)
        if value is not None and not low <= value * factor <= high:
            own = units.angle if name == "orientation_speed" else units.length
            si = "rad" if name == "orientation_speed" else "m"
            raise ServoarmError(
                f"{source}: field 'limits.{name}' = {value:g} {own}{unit}: must lie in "
                f"[{low / factor:g}, {high / factor:g}] {own}{unit} ([{low:g}, {high:g}] {si}{unit})"
            )


def read_task(path, robot: Robot) -> Task:
    path = Path(path)
    spec = read_spec(path, TaskSpec, "task", FORMAT)
    return Task(spec, robot, str(path), path.parent)


def read_path_csv(path, angle_set: str, what: str = "path") -> tuple[np.ndarray, Optional[np.ndarray]]:
    """Poses from a CSV file with a header naming each column and its unit: optional ``t_s``, then
    ``x_m|x_mm, y_.., z_..``, and ``a_rad|a_deg, b_.., c_..`` in `angle_set`. Returns transforms
    (N, 4, 4) and times (N,) [s] or None."""
    if angle_set not in ANGLE_SETS:
        raise ServoarmError(f"{what}: angle set {angle_set!r} is unknown")
    units = {"t": TIME, **{n: LENGTH for n in "xyz"}, **{n: ANGLE for n in "abc"}}
    cols = read_unit_csv(path, units, "t_s, x_m|x_mm, y_.., z_.., a_rad|a_deg, b_.., c_..")
    missing = [n for n in "xyzabc" if n not in cols]
    if missing:
        raise ServoarmError(f"{path}: columns for {', '.join(missing)} are missing")
    times = cols.get("t")
    if times is not None:
        increasing_times(path, times)
    xyzabc = np.stack([cols[n] for n in "xyzabc"], axis=1)
    return matrices_from_xyzabc(xyzabc, angle_set), times


def joints_csv_columns() -> dict[str, dict[str, float]]:
    """The columns of a joint-target CSV and their units: ``t_s``, ``q1`` .. ``q6`` and
    ``reference_q1`` .. ``reference_q6`` in ``rad`` or ``deg``."""
    return {"t": TIME, **{f"{p}q{j}": ANGLE for p in ("", "reference_") for j in range(1, 7)}}


def read_joints_csv(path, robot: Robot, joints_are: str = "dh") -> tuple[np.ndarray, Optional[np.ndarray]]:
    """Joint targets every T_Ax of `robot` from a CSV file with a header naming each column
    and its unit: optional ``t_s`` (then 0, T_Ax, 2 T_Ax, ...), ``q1_rad`` or ``q1_deg`` ..
    ``q6_..``, and optionally ``reference_q1_..`` .. ``reference_q6_..`` (the joints the
    targets are meant to achieve). Angles are DH or, with `joints_are` "controller", the robot
    controller's. Returns DH joints (N, 6) [rad] and the reference (N, 6) [rad] or None."""
    cols = read_unit_csv(path, joints_csv_columns(), "t_s, q1_rad|q1_deg .. q6_.., reference_q1_.. .. reference_q6_..")
    groups = {}
    for prefix in ("", "reference_"):
        present = [f"{prefix}q{j}" in cols for j in range(1, 7)]
        if any(present) and not all(present):
            missing = [f"{prefix}q{j}" for j in range(1, 7) if f"{prefix}q{j}" not in cols]
            raise ServoarmError(f"{path}: columns for {', '.join(missing)} are missing")
        if all(present):
            q = np.stack([cols[f"{prefix}q{j}"] for j in range(1, 7)], axis=1)
            groups[prefix] = robot.dh_from_controller(q) if joints_are == "controller" else q
    if "" not in groups:
        raise ServoarmError(f"{path}: columns q1_rad|q1_deg .. q6_.. (the joint targets) are missing")
    T = robot.dynamics.sample_times.position if robot.dynamics else 4e-3
    if "t" in cols:
        increasing_times(path, cols["t"])
        off = np.abs(cols["t"] - np.arange(len(cols["t"])) * T)
        if off.max() > 1e-6:
            k = int(np.argmax(off))
            raise ServoarmError(
                f"{path}: t_s = {cols['t'][k]:.9g} s in data row {k + 1}; the targets must come every "
                f"T_Ax = {T:g} s of the robot from 0 ({k * T:.9g} s here)"
            )
    return groups[""], groups.get("reference_")


def plan_columns(plan, robot: Robot, angle_set: str) -> dict[str, np.ndarray]:
    """The plan as named columns with units (SI, DH joints), for CSV and Parquet."""
    from ..kinematics.poses import angles_from_rotation
    from ..kinematics.poses import rotation_angle

    T = plan.t[1] - plan.t[0] if len(plan.t) > 1 else 1.0
    step = np.zeros(len(plan.t))
    turn = np.zeros(len(plan.t))
    if len(plan.t) > 1:  # TCP speeds by central differences (one-sided at the ends)
        p = plan.pose[:, :3, 3]
        step = np.linalg.norm(np.gradient(p, T, axis=0), axis=1)
        angle = rotation_angle(plan.pose[:-1, :3, :3], plan.pose[1:, :3, :3]) / T
        turn = np.concatenate([[angle[0]], (angle[1:] + angle[:-1]) / 2, [angle[-1]]])
    # The path parameter s is in m for LIN, CIRC and paths, in rad for a pure turn, a fraction for PTP.
    cols = {
        "t_s": plan.t,
        "move": plan.move,
        "s": plan.s,
        "s_dot": plan.s_dot,
        "s_ddot": plan.s_ddot,
        "x_m": plan.pose[:, 0, 3],
        "y_m": plan.pose[:, 1, 3],
        "z_m": plan.pose[:, 2, 3],
        "tcp_speed_m_s": step,
        "tcp_angular_speed_rad_s": turn,
    }
    angles = angles_from_rotation(plan.pose[:, :3, :3], angle_set)
    for i, name in enumerate("abc"):
        cols[f"{name}_{angle_set}_rad"] = angles[:, i]
    controller = robot.controller_from_dh(plan.q)
    for prefix, values, unit in (
        ("q", plan.q, "rad"),
        ("qd", plan.qd, "rad_s"),
        ("qdd", plan.qdd, "rad_s2"),
        ("qddd", plan.qddd, "rad_s3"),
        ("controller_q", controller, "rad"),
    ):
        for j in range(6):
            cols[f"{prefix}{j + 1}_{unit}"] = values[:, j]
    flags = BRANCH_FLAGS[plan.branch]
    cols.update(arm=flags[:, 0], elbow=flags[:, 1], flip=flags[:, 2], ik_status=plan.status.astype(int))
    return cols
