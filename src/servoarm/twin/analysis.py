"""What comes out of a closed-loop run: target against actual TCP, the transients of each move,
peak joint kinematics, torques and currents, and every limit reached.

All inputs are SI (s, m, rad); the summary labels every value with its unit (lengths in mm and
orientation in degrees where the key says so, as engineers read path accuracy).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .. import _core
from ..io.signals import interpolate_columns
from ..kinematics.poses import rotation_angle
from .results import (
    XYZ,
    LimitReached,
    MoveEnd,
    MoveStart,
    MoveTransients,
    Peaks,
    RunSummary,
    TargetActual,
    TcpDeviation,
)

SPEED_BAND = 0.02  # settled at the start of a move: speed errors within 2 % of the peak target speed
SATURATIONS = {
    "torque limit": _core.TORQUE_LIMIT,
    "voltage limit": _core.VOLTAGE_LIMIT,
    "speed limit": _core.SPEED_LIMIT,
    "joint range": _core.JOINT_LIMIT,
}


@dataclass(frozen=True)
class Tracks:
    """A run on the log's time grid: t (n,) [s]; target and actual TCP transforms (n, 4, 4);
    the plan's joint speeds, accelerations and jerks (n, 6) interpolated to t; the actual jerk
    (n, 6) [rad/s^3] from the logged accelerations."""

    t: np.ndarray
    target: np.ndarray
    actual: np.ndarray
    qd_target: np.ndarray
    qdd_target: np.ndarray
    qddd_target: np.ndarray
    jerk: np.ndarray

    # Computed once (the summary, the files, the figures and the report all read them), read-only.
    @cached_property
    def deviation(self) -> np.ndarray:
        """Actual minus target TCP position (n, 3) [m], at equal times."""
        return _read_only(self.actual[:, :3, 3] - self.target[:, :3, 3])

    @cached_property
    def orientation_deviation(self) -> np.ndarray:
        """Angle between target and actual TCP orientation (n,) [rad]."""
        return _read_only(rotation_angle(self.target[:, :3, :3], self.actual[:, :3, :3]))


def _read_only(values: np.ndarray) -> np.ndarray:
    values.flags.writeable = False
    return values


def tracks(robot, plan, sim) -> Tracks:
    """Target (FK of the interpolated joint targets, or of the plan's reference where it has
    one: a compensated run is measured against the path planned before) and actual (FK of
    the actual joints) TCP."""
    jerk = np.gradient(sim.a, sim.t, axis=0) if len(sim.t) > 1 else np.zeros_like(sim.a)
    target = sim.q_ref if plan.reference is None else interpolate_columns(sim.t, plan.t, plan.reference)
    return Tracks(
        sim.t,
        robot.fk_batch(target),
        robot.fk_batch(sim.q),
        *(interpolate_columns(sim.t, plan.t, x) for x in (plan.qd, plan.qdd, plan.qddd)),
        jerk,
    )


def deviation_summary(tr: Tracks) -> TcpDeviation:
    """Maximum and RMS deviation of the actual from the target TCP at equal times, per base axis
    [mm] and in orientation [deg].

    Parameters
    ----------
    tr : Tracks
        Target and actual TCP of a run.

    Returns
    -------
    TcpDeviation
    """
    d, turn = tr.deviation * 1e3, np.degrees(tr.orientation_deviation)
    return TcpDeviation(
        XYZ(*(float(np.abs(d[:, i]).max()) for i in range(3))),
        XYZ(*(float(np.sqrt(np.mean(d[:, i] ** 2))) for i in range(3))),
        float(np.linalg.norm(d, axis=1).max()),
        float(turn.max()),
        float(np.sqrt(np.mean(turn**2))),
    )


def _span(t: np.ndarray, start: float, end: float, at_least_one: bool = True) -> slice:
    """The log samples from start to end [s] (1 ns to spare: the log's times k T_Ai and the
    plan's k T_Ax may differ by rounding), at least the first at or after start if asked: a
    move may be shorter than the log interval."""
    i0 = int(np.searchsorted(t, start - 1e-9))
    i1 = int(np.searchsorted(t, end + 1e-9, side="right"))
    return slice(i0, max(i1, min(i0 + 1, len(t))) if at_least_one else i1)


def _settling_time(t: np.ndarray, distance: np.ndarray, band: float, t_from: float):
    """Time after t_from [s] from which `distance` stays within `band`; None if it does not
    within the samples given."""
    outside = np.nonzero(distance > band)[0]
    if len(outside) == 0:
        return 0.0
    if outside[-1] == len(t) - 1:
        return None
    return float(t[outside[-1] + 1] - t_from)


def _move_start(plan, sim, tr: Tracks, k: np.ndarray, t_end: float, band: float) -> MoveStart:
    """The start of the move whose plan samples are `k`: the actual TCP's delay (when it has
    moved `band` [m] from where it was, after the target has), its largest deviation while the
    target speeds up (until its path speed first peaks), and the time until the joint speeds
    follow their targets (within SPEED_BAND of the largest target speed, through the first
    half of the move)."""
    t0 = float(plan.t[k[0]])
    speeding_up = _span(tr.t, t0, float(plan.t[k[0] + np.argmax(np.abs(plan.s_dot[k]))]))
    from_start = _span(tr.t, t0, np.inf)
    onset = [
        tr.t[from_start][np.linalg.norm(T[from_start, :3, 3] - T[from_start.start, :3, 3], axis=1) > band]
        for T in (tr.target, tr.actual)
    ]
    first_half = _span(tr.t, t0, (t0 + t_end) / 2)
    speed_error = np.abs(sim.v[first_half] - tr.qd_target[first_half]).max(axis=1)
    peak_target = np.abs(tr.qd_target[_span(tr.t, t0, t_end)]).max()
    return MoveStart(
        float(onset[1][0] - onset[0][0]) if len(onset[0]) and len(onset[1]) else None,
        float(np.linalg.norm(tr.deviation[speeding_up], axis=1).max() * 1e3),
        (_settling_time(tr.t[first_half], speed_error, SPEED_BAND * peak_target, t0) if peak_target > 1e-6 else 0.0),
    )


def _move_end(plan, sim, tr: Tracks, k: np.ndarray, k_end: int, t_next: float, band: float) -> MoveEnd:
    """The end of the move whose plan samples are `k` and whose target stops at sample k_end:
    from then until the next move, how far the TCP overshoots the end point along the last
    direction of motion, how long until it stays within `band` [m], each joint's overshoot
    beyond its end angle."""
    t_end = float(plan.t[k_end])
    after = _span(tr.t, t_end, t_next - 2e-9, at_least_one=False)
    if after.stop <= after.start:
        return MoveEnd(0.0, None, [0.0] * 6)
    p_end = plan.pose[k_end, :3, 3]
    err = tr.actual[after, :3, 3] - p_end
    direction = p_end - plan.pose[max(k_end - 1, 0), :3, 3]
    norm = np.linalg.norm(direction)
    along = err @ (direction / norm) if norm > 1e-12 else np.linalg.norm(err, axis=1)
    beyond = np.sign(plan.q[k_end] - plan.q[k[0]]) * (sim.q[after] - plan.q[k_end])
    return MoveEnd(
        float(max(0.0, along.max()) * 1e3),
        _settling_time(tr.t[after], np.linalg.norm(err, axis=1), band, t_end),
        [float(max(0.0, b)) for b in beyond.max(axis=0)],
    )


def _speed_overshoot(sim, tr: Tracks, t0: float, t_end: float) -> list:
    """Per joint, its largest actual speed over its largest target speed during the move, - 1
    (None for a joint that does not move)."""
    during = _span(tr.t, t0, t_end)
    peak_target, peak_actual = np.abs(tr.qd_target[during]).max(axis=0), np.abs(sim.v[during]).max(axis=0)
    return [float(max(0.0, a / p - 1.0)) if p > 1e-6 else None for a, p in zip(peak_actual, peak_target)]


def move_transients(plan, sim, tr: Tracks, band: float) -> list[MoveTransients]:
    """Per move: when it starts and when its target stops [s], the joints' speed overshoot, and
    the transients at its start and end (_move_start, _move_end).

    Parameters
    ----------
    plan : servoarm.motion.plan.Plan
        The plan run (its moves, path speeds and end points).
    sim : servoarm.drives.simulate.SimulationResult
        The log.
    tr : Tracks
        Target and actual TCP on the log's grid.
    band : float
        The settle band [m].

    Returns
    -------
    list of MoveTransients
        One per move; moves after the end of the log (of a run that stopped early) are left out.
    """
    out = []
    moves = np.unique(plan.move)
    for number, m in enumerate(moves):
        k = np.nonzero(plan.move == m)[0]
        t0 = float(plan.t[k[0]]) + 0.0  # + 0.0: no -0.0 in the summary
        if t0 > tr.t[-1]:
            break
        moving = k[np.abs(plan.s_dot[k]) > 1e-12]
        k_end = min(int(moving[-1]) + 1 if len(moving) else int(k[0]), len(plan.t) - 1)
        t_end = float(plan.t[k_end]) + 0.0
        t_next = float(plan.t[np.nonzero(plan.move == moves[number + 1])[0][0]]) if number + 1 < len(moves) else np.inf
        out.append(
            MoveTransients(
                int(m) + 1,
                t0,
                t_end,
                _speed_overshoot(sim, tr, t0, t_end),
                _move_start(plan, sim, tr, k, t_end, band),
                _move_end(plan, sim, tr, k, k_end, t_next, band),
            )
        )
    return out


def peaks(sim, tr: Tracks) -> Peaks:
    """Largest absolute values per axis, target (the plan) and actual.

    Parameters
    ----------
    sim : servoarm.drives.simulate.SimulationResult
        The log.
    tr : Tracks
        The run on the log's grid (the plan's derivatives, the actual jerk).

    Returns
    -------
    Peaks
    """

    def peak(x):
        return np.abs(x).max(axis=0).tolist()

    return Peaks(
        TargetActual(peak(tr.qd_target), peak(sim.v)),
        TargetActual(peak(tr.qdd_target), peak(sim.a)),
        TargetActual(peak(tr.qddd_target), peak(tr.jerk)),
        peak(sim.motor_torque),
        peak(sim.current),
    )


def limits_reached(robot, sim) -> list[LimitReached]:
    """Every limit that the run reached: the drives' saturations (from the log's bits) and the
    robot's joint speed limits, per axis, with the first time and how many log samples.

    Parameters
    ----------
    robot : servoarm.model.robot.Robot
        The robot that ran.
    sim : servoarm.drives.simulate.SimulationResult
        The log.

    Returns
    -------
    list of LimitReached
    """
    found = []

    def add(what, axis, hit):
        if hit.any():
            found.append(LimitReached(what, axis + 1, float(sim.t[np.argmax(hit)]), int(hit.sum())))

    drive = robot.require_dynamics().drive
    # The torque command is limited by the motor's torque or by what its current limit allows.
    by_current = drive.torque_constant * drive.max_current < drive.max_torque
    for what, bit in SATURATIONS.items():
        for j in range(6):
            name = "current limit" if what == "torque limit" and by_current[j] else what
            add(name, j, (sim.saturation[:, j] & bit) != 0)
    for j in range(6):
        add("joint speed limit", j, np.abs(sim.v[:, j]) > robot.velocity[j] * (1 + 1e-9))
    return found


def summarize(robot, plan, sim, tr: Tracks, band: float, /, **run) -> RunSummary:
    """The summary of one run.

    Parameters
    ----------
    robot : servoarm.model.robot.Robot
        The robot that ran (its drives' limits and joint speed limits).
    plan : servoarm.motion.plan.Plan
        The plan it ran.
    sim : servoarm.drives.simulate.SimulationResult
        The log.
    tr : Tracks
        Target and actual TCP on the log's grid.
    band : float
        The settle band [m]: settled = the TCP this near its end point.
    **run
        The fields of RunSummary that describe the run rather than its log: job, robot,
        robot_file, robot_file_sha256, angle_set, controller, simulation, error.

    Returns
    -------
    RunSummary
    """
    limits = limits_reached(robot, sim)
    return RunSummary(
        **run,
        duration_s=float(tr.t[-1]),
        log_samples=int(len(tr.t)),
        log_interval_s=float(tr.t[1] - tr.t[0]) if len(tr.t) > 1 else None,
        tcp=deviation_summary(tr),
        moves=move_transients(plan, sim, tr, band),
        settle_band_m=band,
        peaks=peaks(sim, tr),
        limits_reached=limits,
        warnings=[e.describe() for e in limits],
        plan_events=list(plan.events),
    )
