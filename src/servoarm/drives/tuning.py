"""Tuning of the drive cascade per axis: current loop equivalent, speed PI by the symmetrical
(or magnitude) optimum with a setpoint filter, position P gain from a chosen damping.

The rules are those of Groß, Hamann, Wiegärtner (Elektrische Vorschubantriebe, 2006) as worked
through in reference/cascade-tuning.md. Times in s, J in kg m^2 (total inertia at the motor
shaft), K_P in Nm s/rad (speed error to motor torque), K_v in 1/s.

Two presets: ``paper`` reproduces the paper's Table 2 (and says where it departs from the
rules), ``consistent`` applies the rules as the theory states them.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..io.errors import ServoarmError
from ..model.dynamics import SampleTimes

PRESETS = ("paper", "consistent")
UNITS = {
    "J": "kg m^2",
    "T_Ei": "s",
    "T_En": "s",
    "T_N": "s",
    "K_P": "Nm s/rad",
    "T_n": "s",
    "T_Gn": "s",
    "T_x": "s",
    "K_v": "1/s",
}
SPEED_RULES = ("symmetrical", "magnitude")
PAPER_T_EI = 3.6e-4  # Table 2, s
PAPER_POSITION_DAMPING = 7.07
SPEED_LOOP_DAMPING = 0.707  # the paper's "high damping (0.707)" for T_En


@dataclass(frozen=True)
class AxisTuning:
    """The controller parameters of one axis, named after the paper's signs (SI units).

    T_n is None for a P-only speed controller (magnitude optimum on an integrating plant),
    T_Gn 0 for no setpoint filter.
    """

    J: float
    T_Ei: float
    T_N: float
    K_P: float
    T_n: float | None
    T_Gn: float
    T_En: float
    T_x: float
    K_v: float
    rules: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


def _round_significant(x: float, digits: int) -> float:
    return float(f"{x:.{digits - 1}e}")


def tune_axis(
    J: float,
    times: SampleTimes,
    preset: str = "consistent",
    damping: float | None = None,
    speed_rule: str = "symmetrical",
) -> AxisTuning:
    """Tune one axis of total motor-side inertia J [kg m^2]. `damping` is that of the position
    loop (default: 7.07 for ``paper``, 0.707 for ``consistent``)."""
    if preset not in PRESETS:
        raise ServoarmError(f"preset {preset!r} is unknown; allowed: {', '.join(PRESETS)}")
    if speed_rule not in SPEED_RULES:
        raise ServoarmError(f"speed rule {speed_rule!r} is unknown; allowed: {', '.join(SPEED_RULES)}")
    if not (math.isfinite(J) and J > 0):
        raise ServoarmError(f"inertia J = {J!r} kg m^2 must be positive")
    if damping is not None and not (math.isfinite(damping) and 1e-3 <= damping <= 1e3):
        raise ServoarmError(f"damping {damping!r}: must lie in [0.001, 1000]")
    T_Ai, T_An, T_Ax = times.current, times.speed, times.position
    rules, notes = {}, []

    if preset == "paper":
        T_Ei = PAPER_T_EI
        rules["T_Ei"] = "given (Table 2): 2 T_si with T_si = 1.44 T_Ai"
        notes.append(
            f"T_Ei = {PAPER_T_EI:g} s does not follow from T_Ai alone; the usual T_si = 1.5 T_Ai "
            f"gives 2 T_si = {3 * T_Ai:.4g} s"
        )
    else:
        T_Ei = 2 * 1.5 * T_Ai
        rules["T_Ei"] = "2 T_si, T_si = T_Ai + T_Ai/2 (magnitude-optimum current loop)"
    T_N = T_Ei + 2 * T_An
    rules["T_N"] = "T_Ei + T_An (dead time) + T_An/2 (hold) + T_An/2 (speed from angle difference)"

    if speed_rule == "symmetrical":
        K_P, T_n, T_Gn = J / (2 * T_N), 4 * T_N, 4 * T_N
        rules["K_P"] = "J / (2 T_N) (symmetrical optimum, a = 2)"
        rules["T_n"] = "4 T_N (symmetrical optimum, a^2 T_N)"
        rules["T_Gn"] = "T_n (setpoint filter cancels the PI zero)"
    else:
        K_P, T_n, T_Gn = J / (2 * T_N), None, 0.0
        rules["K_P"] = "J / (2 T_N) (magnitude optimum on the integrating plant: P controller)"
        rules["T_n"] = "none (no integral action)"
        rules["T_Gn"] = "none (no zero to cancel)"

    if preset == "paper" or speed_rule == "magnitude":
        D_n = SPEED_LOOP_DAMPING if preset == "paper" else 1 / math.sqrt(2)  # the paper writes 0.707
        T_En = 4 * D_n**2 * T_N
        rules["T_En"] = f"4 D^2 T_N with D = {D_n:.6g} (2 T_N, the magnitude-optimum equivalent)"
        if speed_rule == "symmetrical":
            notes.append(
                f"T_En = 2 T_N = {T_En:.4g} s understates the lag of the symmetrical-optimum loop with "
                f"its setpoint filter, whose first-order equivalent is 4 T_N = {4 * T_N:.4g} s"
            )
    else:
        T_En = 4 * T_N
        rules["T_En"] = "4 T_N (first-order equivalent of the symmetrical-optimum loop with setpoint filter)"

    if preset == "paper":
        T_x = _round_significant(T_Gn, 2) + _round_significant(T_En, 2) + 1.5 * T_Ax
        rules["T_x"] = "T_Gn + T_En + 1.5 T_Ax with T_Gn and T_En rounded as Table 2 prints them"
        notes.append(
            f"T_x = {T_x:.4g} s follows from no clean rule; with exact values T_Gn + T_En + 1.5 T_Ax "
            f"= {T_Gn + T_En + 1.5 * T_Ax:.4g} s, the textbook T_En + 2 T_Ax = {T_En + 2 * T_Ax:.4g} s"
        )
        D = PAPER_POSITION_DAMPING if damping is None else damping
    else:
        T_x = T_En + 1.5 * T_Ax
        rules["T_x"] = "T_En + T_Ax (dead time) + T_Ax/2 (hold; the angle is sampled, not averaged)"
        D = 1 / math.sqrt(2) if damping is None else damping
    K_v = 1 / (4 * D**2 * T_x)
    rules["K_v"] = f"1 / (4 D^2 T_x) with damping D = {D:g}"
    if preset == "paper" and damping is None:
        notes.append(
            f"K_v = {K_v:.4g} 1/s needs D = 7.07; the paper's own rule K_v <= 1/(2 T_x) (formula 1, "
            f"D = 0.707) gives {1 / (2 * T_x):.4g} 1/s, 100 times more"
        )
    return AxisTuning(J, T_Ei, T_N, K_P, T_n, T_Gn, T_En, T_x, K_v, rules, notes)


def tune_robot(
    robot, preset: str = "consistent", damping: float | None = None, speed_rule: str = "symmetrical", at=None
) -> list[AxisTuning]:
    """Tune all six axes of a robot with dynamics, with each axis' total motor-side inertia at
    the joint vector `at` (DH, rad; default the zero pose, where the paper tuned axis 1)."""
    dyn = robot.require_dynamics()
    q = np.zeros(6) if at is None else robot.checked_joints(at, "at", single=True)
    inertias = dyn.motor_side_inertia(q)
    return [tune_axis(float(J), dyn.sample_times, preset, damping, speed_rule) for J in inertias]


def tuning_report(
    robot, preset: str = "consistent", damping: float | None = None, speed_rule: str = "symmetrical", at=None
) -> dict:
    """The tuning of every axis as `servoarm tune --json` prints it (SI units)."""
    axes = tune_robot(robot, preset, damping, speed_rule, at)
    return {
        "robot": robot.name,
        "preset": preset,
        "speed_rule": speed_rule,
        "sample_times": vars(robot.dynamics.sample_times),
        "axes": [a.to_dict() for a in axes],
    }
