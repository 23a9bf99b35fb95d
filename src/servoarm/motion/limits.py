"""Joint-limit fitting: the joint jerk limits a plan keeps, and how many times a sampled move
must be slowed down as a whole to keep the joint speed, acceleration and jerk limits (or, with
``refuse``, the error that names the joint, the limit and the place)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..io.errors import ServoarmError
from ..model.robot import Robot

if TYPE_CHECKING:
    from .planner import Planner


def joint_jerk_limits(robot: Robot) -> np.ndarray:
    """The robot's joint jerk limits [rad/s^3], or, where its file has none, the acceleration
    limit reached in 50 ms."""
    return robot.jerk if robot.jerk is not None else robot.acceleration / 0.05


def limit_ratios(planner: Planner, piece: dict, exact_scaling: bool = True, check_jerk: bool = True) -> list:
    """Per sample and joint, the sampled speed, acceleration and jerk of `piece` over their
    limits: three (N, 6) arrays. exact_scaling: as the factors by which a smooth move must be
    slowed down for each (the ratio, its square root, its cube root); check_jerk: else the
    jerk's are 0."""
    r = planner.robot
    ratios = [
        np.abs(piece["qd"]) / r.velocity,
        np.abs(piece["qdd"]) / r.acceleration,
        np.abs(piece["qddd"]) / planner.jerk * check_jerk,
    ]
    return [ratios[0], np.sqrt(ratios[1]), np.cbrt(ratios[2])] if exact_scaling else ratios


def joint_limit_factor(
    planner: Planner, index: int, piece: dict, exact_scaling: bool = True, check_jerk: bool = True
) -> float:
    """How many times the move must be slowed down (1: not at all); with "refuse" an error.

    Slowing a smooth move down by f divides its speeds by f, accelerations by f^2 and jerks
    by f^3 (exact_scaling). At a corner of a path the sampled acceleration and jerk fall only
    with 1/f, so later attempts take the ratios as they are. check_jerk: also the jerk limits."""
    r = planner.robot
    ratios = limit_ratios(planner, piece, exact_scaling, check_jerk)
    worst = [float(x.max(initial=0.0)) for x in ratios]
    if max(worst) <= 1.0 + 1e-6:  # what sampling the slowed profile anew can leave
        return 1.0
    if planner.on_joint_limit == "refuse":
        kind = int(np.argmax(worst))
        k, j = np.unravel_index(np.argmax(ratios[kind]), ratios[kind].shape)
        value = np.abs((piece["qd"], piece["qdd"], piece["qddd"])[kind][k, j])
        limit = (r.velocity, r.acceleration, planner.jerk)[kind][j]
        unit = ("rad/s", "rad/s^2", "rad/s^3")[kind]
        raise ServoarmError(
            f"move {index + 1} at t = {piece['t'][k]:.4f} s (s = {piece['s'][k]:.6g}): joint "
            f"{r.joint_names[j]} {('speed', 'acceleration', 'jerk')[kind]} {value:.4g} {unit} "
            f"exceeds its limit {limit:.4g} {unit}"
        )
    # A little more: the slowed move's peaks fall between other samples.
    return max(worst) * (1 + 1e-3)
