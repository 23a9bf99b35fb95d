"""The closed-loop simulation: six drive cascades against the multi-body model (C++).

    result = simulate(robot, q_targets)          # targets (N, 6) [rad] at T_Ax

Units: s, rad, rad/s, rad/s^2, Nm, A. Joint quantities are DH joint angles; speed_ref and
motor_speed are motor-side speeds [rad/s] (q_motor = gear_ratio * q_joint).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Optional

import numpy as np

from . import _core
from .errors import ServoarmError
from .tuning import AxisTuning, tune_robot

INTEGRATORS = {"euler": 0, "rk4": 1}


@dataclass(frozen=True)
class SimulationOptions:
    """How to run the closed loop.

    integrator: "euler" (semi-implicit, one dynamics evaluation per step) or "rk4" (four);
    substeps: integration steps per current-controller sample T_Ai; log_every: log every n-th
    speed-controller sample; settle_time [s]: simulated time after the last target;
    start_from_holding: controllers start holding the robot against gravity (else from zero
    torque, so that the robot first sags); current_model: "equivalent" (the paper's first-order
    lag T_Ei) or "explicit" (R-L motor with a PI current controller, needs the drives' circuit
    data); velocity_feedforward and torque_feedforward: 0..1 (the torque from the model's
    inverse dynamics of the targets without gravity; needs target speeds and accelerations);
    speed_feedforward_lead, torque_feedforward_lead [s]: the feedforwards take the targets this
    much ahead, to make up for the delay of what they feed (None: see feedforward_leads);
    fine_interpolation: the speed setpoint is interpolated linearly over each T_Ax.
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

    def check(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise ServoarmError(f"integrator {self.integrator!r} is unknown; allowed: {', '.join(INTEGRATORS)}")
        if self.current_model not in ("equivalent", "explicit"):
            raise ServoarmError(f"current_model {self.current_model!r} is unknown; allowed: equivalent, explicit")
        for name in ("substeps", "log_every"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ServoarmError(f"{name} = {value!r}: must be a whole number >= 1")
        for name in ("velocity_feedforward", "torque_feedforward"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0 <= value <= 1):
                raise ServoarmError(f"{name} = {value!r}: must lie in [0, 1]")
        for name in ("settle_time", "speed_feedforward_lead", "torque_feedforward_lead"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value >= 0):
                raise ServoarmError(f"{name} = {value!r} s: must be >= 0")


def feedforward_leads(times, tuning: list[AxisTuning], fine_interpolation: bool) -> tuple[float, float]:
    """How far ahead [s] the speed and the torque feedforward look, by default: the delay of
    what they feed. The position controller's output acts one T_Ax later and is held (T_Ax / 2
    on average; interpolated, T_Ax); the speed setpoint then passes the filter T_Gn (or, without
    one, the loop's lag T_En) and is compared with a speed measured T_An / 2 late. A torque acts
    one T_An after the speed controller and passes the current loop T_Ei."""
    hold = times.position * (2.0 if fine_interpolation else 1.5)
    lag = float(np.mean([t.T_Gn if t.T_Gn > 0 else t.T_En for t in tuning]))
    return (hold + lag - times.speed / 2, 1.5 * times.position + times.speed + float(np.mean([t.T_Ei for t in tuning])))


def cascade_table(robot, tuning: list[AxisTuning], options: SimulationOptions) -> np.ndarray:
    """The (6, 16) per-axis parameter table of the C++ cascade (see cpp/bindings/module.cpp)."""
    dyn = robot.require_dynamics()
    times = dyn.sample_times
    rows = []
    for j, (t, d) in enumerate(zip(tuning, dyn.spec.drives)):
        explicit = options.current_model == "explicit"
        if explicit and d.circuit is None:
            raise ServoarmError(f"robot {robot.name}: drive {j + 1} has no 'circuit' data, which the explicit "
                                "current loop needs")
        c = d.circuit
        # Current PI by the magnitude optimum: T_ni = L / R, K_Pi = L / (2 T_si), T_si = 1.5 T_Ai.
        current = ([1.0, d.torque_constant, t.T_Ei, c.resistance, c.inductance, c.back_emf_constant,
                    c.inductance / (3.0 * times.current), c.inductance / c.resistance, c.voltage_limit]
                   if explicit else [0.0, d.torque_constant, t.T_Ei, 0, 0, 0, 0, 0, 0])
        rows.append([t.K_v, options.velocity_feedforward, d.max_speed, t.K_P, t.T_n or 0.0, t.T_Gn, d.max_torque,
                     *current])
    return np.array(rows, float)


@dataclass(frozen=True)
class SimulationResult:
    """Log arrays: t (n,) [s]; per axis (n, 6): q, v, a, q_ref, following_error (q_ref - q) [rad,
    rad/s, rad/s^2]; motor_torque [Nm], current [A]; speed_ref, motor_speed (motor side, rad/s);
    saturation (bits TORQUE_LIMIT, VOLTAGE_LIMIT, SPEED_LIMIT of servoarm._core)."""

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
    saturation: np.ndarray
    tuning: list


class SimulationDiverged(ServoarmError):
    """The state left physical bounds; `result` holds the log up to that moment."""

    def __init__(self, message: str, result: SimulationResult):
        super().__init__(message)
        self.result = result


def simulate(robot, q_targets, tuning: Optional[list[AxisTuning]] = None, v_targets=None, a_targets=None,
             options: SimulationOptions = SimulationOptions()) -> SimulationResult:
    """Run the closed loop on joint targets q_targets (N, 6) [rad] sampled at the robot's T_Ax,
    starting at rest at the first target. `tuning`: per-axis controller parameters (default:
    the ``consistent`` preset at the zero pose). v_targets, a_targets (N, 6): target speeds and
    accelerations for the feedforward."""
    dyn = robot.require_dynamics()
    options.check()
    tuning = tuning if tuning is not None else tune_robot(robot, "consistent")
    if len(tuning) != 6:
        raise ServoarmError(f"tuning: {len(tuning)} axes given, 6 needed")
    q = np.ascontiguousarray(robot.checked_joints(q_targets, "q_targets").reshape(-1, 6))
    extra = [None if x is None else np.ascontiguousarray(robot.checked_joints(x, name).reshape(-1, 6))
             for x, name in ((v_targets, "v_targets"), (a_targets, "a_targets"))]
    times = dyn.sample_times
    speed_lead, torque_lead = feedforward_leads(times, tuning, options.fine_interpolation)
    speed_lead = speed_lead if options.speed_feedforward_lead is None else options.speed_feedforward_lead
    torque_lead = torque_lead if options.torque_feedforward_lead is None else options.torque_feedforward_lead
    try:
        log = _core.simulate(dyn._core, cascade_table(robot, tuning, options), q, *extra, times.current, times.speed,
                             times.position, INTEGRATORS[options.integrator], options.substeps, options.log_every,
                             options.settle_time, options.start_from_holding, options.fine_interpolation,
                             options.torque_feedforward, speed_lead, torque_lead)
    except ValueError as exc:
        raise ServoarmError(str(exc)) from None
    error = log.pop("error")
    result = SimulationResult(**log, tuning=tuning)
    if error:
        raise SimulationDiverged(error, result)
    return result
