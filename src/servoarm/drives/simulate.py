"""The closed-loop simulation: six drive cascades against the multi-body model (C++).

    result = simulate(robot, None, q_targets)    # default controllers; targets (N, 6) [rad] at T_Ax

Units: s, rad, rad/s, rad/s^2, Nm, A. Joint quantities are DH joint angles; speed_ref and
motor_speed are motor-side speeds [rad/s] (q_motor = gear_ratio * q_joint).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, fields
from typing import Literal, Optional

import numpy as np

from .. import _core
from ..io.errors import ServoarmError
from ..model.dynamics import core_struct
from .tuning import AxisTuning, tune_robot

INTEGRATORS = ("euler", "rk4")
CURRENT_MODELS = ("equivalent", "explicit")


@dataclass(frozen=True)
class SimulationOptions:
    """How to run the closed loop. The C++ core's SimulationOptions has the same fields
    (`to_core`).

    Parameters
    ----------
    integrator : {"euler", "rk4"}
        "euler": semi-implicit, one dynamics evaluation per step; "rk4": classic Runge-Kutta,
        four.
    substeps : int
        Integration steps per current-controller sample T_Ai. With elastic joints (the robot
        file's ``elasticity`` blocks) the least: the simulator takes as many as the stiffest
        joint needs (h times the fastest rate of the linearised robot at most 0.15 for euler,
        0.3 for rk4; see docs/elastic-joints.md).
    log_every : int
        Log every n-th speed-controller sample.
    settle_time : float
        Simulated time after the last target [s].
    start_from_holding : bool
        The controllers start holding the robot against gravity (else from zero torque, so
        that the robot first sags).
    current_model : {"equivalent", "explicit"}
        "equivalent": the paper's first-order lag T_Ei; "explicit": an R-L motor with a PI
        current controller (needs the drives' ``circuit`` data).
    velocity_feedforward, torque_feedforward : float
        0..1. The torque is the model's inverse dynamics of the targets without gravity; both
        need the target speeds, the torque also their accelerations.
    speed_feedforward_lead, torque_feedforward_lead : float or None
        The feedforwards take the targets this much ahead [s], to make up for the delay of what
        they feed (None: `feedforward_leads`).
    fine_interpolation : bool
        The speed setpoint is interpolated linearly over each T_Ax.
    max_substeps : int
        The most substeps an elastic robot may need; a stiffer one is refused.
    initial_deflection : tuple of 6 float or None
        theta - q of the elastic joints at the start, at rest [rad] (None: the springs carry the
        holding torques, or nothing without start_from_holding).
    """

    integrator: Literal["euler", "rk4"] = "euler"
    substeps: int = 1
    log_every: int = 1
    settle_time: float = 0.0
    start_from_holding: bool = True
    current_model: Literal["equivalent", "explicit"] = "equivalent"
    velocity_feedforward: float = 0.0
    torque_feedforward: float = 0.0
    speed_feedforward_lead: Optional[float] = None
    torque_feedforward_lead: Optional[float] = None
    fine_interpolation: bool = False
    max_substeps: int = 64
    initial_deflection: Optional[tuple[float, ...]] = None

    def check(self) -> None:
        """Raise a ServoarmError naming the first field outside its range."""
        if self.integrator not in INTEGRATORS:
            raise ServoarmError(f"integrator {self.integrator!r} is unknown; allowed: {', '.join(INTEGRATORS)}")
        if self.current_model not in CURRENT_MODELS:
            raise ServoarmError(
                f"current_model {self.current_model!r} is unknown; allowed: {', '.join(CURRENT_MODELS)}"
            )
        for name in ("substeps", "log_every", "max_substeps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
                raise ServoarmError(f"{name} = {value!r}: must be a whole number >= 1")
        for name in ("velocity_feedforward", "torque_feedforward"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0 <= value <= 1):
                raise ServoarmError(f"{name} = {value!r}: must lie in [0, 1]")
        if self.max_substeps < self.substeps:
            raise ServoarmError(f"max_substeps = {self.max_substeps}: must be >= substeps = {self.substeps}")
        if self.initial_deflection is not None:
            x = np.asarray(self.initial_deflection, float)
            if x.shape != (6,) or not np.all(np.isfinite(x)):
                raise ServoarmError(f"initial_deflection = {self.initial_deflection!r}: must be 6 finite angles [rad]")
        for name in ("settle_time", "speed_feedforward_lead", "torque_feedforward_lead"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value >= 0):
                raise ServoarmError(f"{name} = {value!r} s: must be >= 0")

    def to_core(self, speed_lead: float, torque_lead: float) -> _core.SimulationOptions:
        """The C++ struct of the same fields.

        Parameters
        ----------
        speed_lead, torque_lead : float
            The feedforward leads [s] that None stands for (`feedforward_leads`).

        Returns
        -------
        servoarm._core.SimulationOptions
        """
        return core_struct(
            _core.SimulationOptions(),
            {
                **vars(self),
                "integrator": getattr(_core.Integrator, self.integrator),
                "initial_deflection": None
                if self.initial_deflection is None
                else np.array(self.initial_deflection, float),
                "current_model": getattr(_core.CurrentModel, self.current_model),
                "speed_feedforward_lead": speed_lead
                if self.speed_feedforward_lead is None
                else self.speed_feedforward_lead,
                "torque_feedforward_lead": torque_lead
                if self.torque_feedforward_lead is None
                else self.torque_feedforward_lead,
            },
        )


def feedforward_leads(times, tuning: list[AxisTuning], fine_interpolation: bool) -> tuple[float, float]:
    """How far ahead [s] the speed and the torque feedforward look, by default: the delay of
    what they feed. The position controller's output acts one T_Ax later and is held (T_Ax / 2
    on average; interpolated, T_Ax); the speed setpoint then passes the filter T_Gn (or, without
    one, the loop's lag T_En) and is compared with a speed measured T_An / 2 late. A torque acts
    one T_An after the speed controller and passes the current loop T_Ei."""
    hold = times.position * (2.0 if fine_interpolation else 1.5)
    lag = float(np.mean([t.T_Gn if t.T_Gn > 0 else t.T_En for t in tuning]))
    return (hold + lag - times.speed / 2, 1.5 * times.position + times.speed + float(np.mean([t.T_Ei for t in tuning])))


def axis_cascades(robot, tuning: list[AxisTuning], current_model: str) -> list[_core.AxisCascade]:
    """The six C++ drive cascades of the robot's drives with the given gains; current_model
    "explicit" adds the motor circuits with a current PI by the magnitude optimum."""
    dyn = robot.require_dynamics()
    axes = []
    for j, (t, d) in enumerate(zip(tuning, dyn.spec.drives)):
        axis = _core.AxisCascade()
        axis.position.K_v, axis.position.speed_limit = t.K_v, d.max_speed
        axis.speed.K_P, axis.speed.T_n, axis.speed.T_Gn = t.K_P, t.T_n or 0.0, t.T_Gn
        # The torque limit: the motor's, or what its current limit allows.
        axis.speed.torque_limit = min(d.max_torque, d.torque_constant * d.max_current)
        axis.current.K_m, axis.current.T_Ei = d.torque_constant, t.T_Ei
        if current_model == "explicit":
            c = d.circuit
            if c is None:
                raise ServoarmError(
                    f"robot {robot.name}: drive {j + 1} has no 'circuit' data, which the explicit current loop needs"
                )
            axis.current.R, axis.current.L, axis.current.k_e = c.resistance, c.inductance, c.back_emf_constant
            # Current PI by the magnitude optimum: T_ni = L / R, K_Pi = L / (2 T_si), T_si = 1.5 T_Ai.
            axis.current.K_Pi = c.inductance / (3.0 * dyn.sample_times.current)
            axis.current.T_ni, axis.current.voltage_limit = c.inductance / c.resistance, c.voltage_limit
        axes.append(axis)
    return axes


@dataclass(frozen=True)
class SimulationResult:
    """Log arrays: t (n,) [s]; per axis (n, 6): q, v [rad, rad/s]; a [rad/s^2], the acceleration
    of the integration step that ended at t (0 at t = 0); q_ref, the target at t (linear between
    its samples) and following_error = q_ref - q [rad]; motor_torque = K_m i [Nm], current [A];
    torque_command, the speed controller's output [Nm]; speed_ref, the position controller's
    motor speed setpoint before the filter, and motor_speed, measured from the encoder [rad/s];
    saturation (bits TORQUE_LIMIT, VOLTAGE_LIMIT, SPEED_LIMIT, JOINT_LIMIT of servoarm._core).

    With elastic joints (else None): motor_angle theta and motor_velocity [rad, rad/s], the motor
    side over the gear ratio (= q and v on rigid axes), and spring_torque tau_s [Nm] (0 on rigid
    axes). substeps: the integration steps per T_Ai that were taken."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    q_ref: np.ndarray
    following_error: np.ndarray
    motor_torque: np.ndarray
    current: np.ndarray
    speed_ref: np.ndarray
    motor_speed: np.ndarray
    torque_command: np.ndarray
    saturation: np.ndarray
    tuning: list
    motor_angle: Optional[np.ndarray] = None
    motor_velocity: Optional[np.ndarray] = None
    spring_torque: Optional[np.ndarray] = None
    substeps: int = 1


class SimulationDiverged(ServoarmError):
    """The state left physical bounds; `result` holds the log up to that moment."""

    def __init__(self, message: str, result: SimulationResult):
        super().__init__(message)
        self.result = result


MAX_LOG_ROWS = 20_000_000  # about 10 GB of log at 11 channels of 6 doubles


def _series_on_targets(x, name: str, n: int) -> np.ndarray:
    """A (n, 6) series of finite values on the targets' grid, or one message naming it."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ServoarmError(f"{name}: not an array of numbers") from None
    if a.shape != (n, 6):
        raise ServoarmError(f"{name}: shape {a.shape} is not ({n}, 6), one row per target")
    if not np.all(np.isfinite(a)):
        raise ServoarmError(f"{name}: has a non-finite value (NaN or Inf)")
    return np.ascontiguousarray(a)


def simulate(
    robot,
    controllers: Optional[list[AxisTuning]],
    targets,
    options: SimulationOptions = SimulationOptions(),
    v_targets=None,
    a_targets=None,
    progress=None,
    wrench=None,
    motor_torque_feedforward=None,
) -> SimulationResult:
    """Run the closed loop on joint targets sampled at the robot's T_Ax, starting at rest at the
    first target.

    Parameters
    ----------
    robot : servoarm.model.robot.Robot
        The robot, with its dynamics (and payload).
    controllers : list of six AxisTuning, or None
        The per-axis tuning (None: the ``consistent`` preset at the zero pose).
    targets : array_like (N, 6)
        Joint targets [rad], one row per T_Ax.
    options : SimulationOptions
        How to run the loop.
    v_targets, a_targets : array_like (N, 6), optional
        The targets' speeds and accelerations [rad/s, rad/s^2], which the speed and torque
        feedforward need.
    progress : callable, optional
        Called with the simulated time [s] every 0.1 s or so; an exception it raises, or
        Ctrl-C, stops the run.
    wrench : array_like (N, 6), optional
        The wrench that a process exerts on the TCP [N, N, N, Nm, Nm, Nm], world frame, its
        moment about the TCP, one row per target (linear between rows, held after the last); it
        acts on the joints as J(q)^T w at the actual link angles, for rigid and elastic joints
        alike.
    motor_torque_feedforward : array_like (N, 6), optional
        A motor-side torque series [Nm] on the same grid, added to each speed controller's
        output before the torque limit (a controller's own feedforward table).

    Returns
    -------
    SimulationResult
        The log, every speed-controller sample (or every log_every-th).

    Raises
    ------
    SimulationDiverged
        The state left physical bounds; its ``result`` holds the log up to then.
    servoarm.io.errors.ServoarmError
        An input outside what is allowed, named with its value.
    """
    dyn = robot.require_dynamics()
    if not isinstance(options, SimulationOptions):
        raise ServoarmError(f"options: {type(options).__name__} given, a SimulationOptions is needed")
    options.check()
    tuning = controllers if controllers is not None else tune_robot(robot, "consistent")
    if len(tuning) != 6 or not all(isinstance(t, AxisTuning) for t in tuning):
        raise ServoarmError("controllers: six AxisTuning (servoarm.drives.tuning) are needed, one per axis")
    arrays = []
    for x, name in ((targets, "targets"), (v_targets, "v_targets"), (a_targets, "a_targets")):
        if x is None:
            arrays.append(None)
            continue
        a = robot.checked_joints(x, name)
        if a.ndim != 2:
            raise ServoarmError(f"{name}: shape {a.shape} is not (N, 6)")
        arrays.append(np.ascontiguousarray(a))
    q, v, a = arrays
    inputs = []
    for x, name in ((wrench, "wrench"), (motor_torque_feedforward, "motor_torque_feedforward")):
        inputs.append(None if x is None else _series_on_targets(x, name, len(q)))
    if options.velocity_feedforward > 0 and v is None:
        raise ServoarmError("velocity_feedforward needs v_targets (the target speeds)")
    if options.torque_feedforward > 0 and (v is None or a is None):
        raise ServoarmError("torque_feedforward needs v_targets and a_targets (the target speeds and accelerations)")
    outside = ~robot.within_limits(q)
    if np.any(outside):
        k = int(np.argmax(outside))
        j = int(np.argmax((q[k] < robot.lower - 1e-9) | (q[k] > robot.upper + 1e-9)))
        raise ServoarmError(
            f"targets: sample {k} puts joint {robot.joint_names[j]} at {np.degrees(q[k, j]):.3f} deg, "
            f"outside its range [{np.degrees(robot.lower[j]):.3f}, {np.degrees(robot.upper[j]):.3f}] deg"
        )
    times = dyn.sample_times
    rows = ((len(q) - 1) * times.position + options.settle_time) / times.speed / options.log_every
    if rows > MAX_LOG_ROWS:
        raise ServoarmError(
            f"the log would hold {rows:.3g} samples (more than {MAX_LOG_ROWS:.0e}); "
            "log less often with log_every, or simulate a shorter time"
        )
    core_options = options.to_core(*feedforward_leads(times, tuning, options.fine_interpolation))
    try:
        # A workspace of this run's own: runs on other threads share only the immutable model.
        workspace = dyn.workspace()
        simulator = _core.Simulator(
            workspace,
            axis_cascades(robot, tuning, options.current_model),
            times.to_core(),
            core_options,
            _core.JointLimits(robot.lower, robot.upper),
        )
        log = simulator.run(q, v, a, progress, *inputs)
    except ValueError as exc:
        raise ServoarmError(str(exc)) from None
    # log.interrupted: only by an exception in `progress` or a signal, which is raised above.
    result = SimulationResult(
        **{f.name: getattr(log, f.name) for f in fields(SimulationResult) if f.name != "tuning"}, tuning=tuning
    )
    if log.error:
        raise SimulationDiverged(log.error, result)
    return result
