"""The moves a plan is made of (PTP, LIN, CIRC, paths of poses, joint targets) and the
Cartesian limits; runs of LINs that blend into each other are grouped into one move.

Units: m, rad, s; poses as servoarm.kinematics.poses.Pose, joints as DH angles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..io.errors import ServoarmError
from ..kinematics.poses import Pose


@dataclass(frozen=True)
class CartesianLimits:
    """The Cartesian limits of a plan's path moves.

    Parameters
    ----------
    speed : float
        Path speed of the TCP [m/s].
    acceleration : float
        Path acceleration [m/s^2]; on curves half of it is left for the centripetal v^2 kappa.
    jerk : float
        Path jerk [m/s^3].
    orientation_speed : float
        Speed of the TCP's reorientation [rad/s].
    """

    speed: float = 0.5
    acceleration: float = 2.0
    jerk: float = 20.0
    orientation_speed: float = 1.0


@dataclass(frozen=True)
class Lin:
    """A straight TCP line to `to`, the orientation by SLERP.

    Parameters
    ----------
    to : Pose
        The end pose in the world frame.
    speed : float, optional
        Path speed of this move [m/s]; default (None) the limit's.
    dwell : float
        Time to stay at the end [s].
    blend : float
        An approximation radius [m]: the TCP does not stop at `to` but leaves the line this far
        before it on a smooth curve into the next LIN (0: it stops).
    """

    to: Pose
    speed: Optional[float] = None
    dwell: float = 0.0
    blend: float = 0.0


@dataclass(frozen=True)
class Circ:
    """An arc through the point `via` (3,) [m] to `to`; orientation by SLERP from start to end."""

    via: np.ndarray
    to: Pose
    speed: Optional[float] = None
    dwell: float = 0.0


@dataclass(frozen=True)
class Ptp:
    """A joint move to the DH joints `joints` [rad] or to a Pose (solved in the current
    configuration, nearest); all axes arrive together. speed_factor scales the joint limits."""

    to: Pose | None = None
    joints: Optional[np.ndarray] = None
    speed_factor: float = 1.0
    dwell: float = 0.0


@dataclass(frozen=True)
class PathMove:
    """Poses (N, 4, 4) to pass through: with times (N,) [s] followed as stamped, else at the path
    speed along the polyline (position linear, orientation by SLERP between the poses)."""

    poses: np.ndarray
    times: Optional[np.ndarray] = None
    speed: Optional[float] = None
    dwell: float = 0.0


@dataclass(frozen=True)
class JointPath:
    """Joint targets (N, 6) [rad, DH] every T_Ax of the robot, followed as given from the
    current joints (its first sample is where the robot is). reference (N, 6) [rad, DH]: the
    joints these targets are meant to achieve (the path planned before a compensation); a run
    measures the TCP's deviation against them instead of against the targets."""

    joints: np.ndarray
    reference: Optional[np.ndarray] = None
    dwell: float = 0.0


@dataclass(frozen=True)
class BlendedLins:
    """LIN moves joined by their blend radii: one path, one profile, no stop at the corners."""

    lins: tuple
    speed: Optional[float]
    dwell: float


MOVE_TYPES = (Lin, Circ, Ptp, PathMove, JointPath)


def group_blends(moves: Sequence) -> list:
    """(index of the first move, move) pairs, each run of LINs that blend into a following LIN
    made one move."""
    if len(moves) == 0:
        raise ServoarmError("no moves to plan")
    out, run = [], []
    for i, move in enumerate(moves):
        if not isinstance(move, MOVE_TYPES):
            raise ServoarmError(f"move {i + 1}: {type(move).__name__} is no move (Lin, Circ, Ptp, PathMove, JointPath)")
        if not (isinstance(move.dwell, (int, float)) and np.isfinite(move.dwell) and move.dwell >= 0):
            raise ServoarmError(f"move {i + 1}: dwell {move.dwell!r} s must be >= 0")
        blend = getattr(move, "blend", 0.0)
        if not (np.isfinite(blend) and (blend == 0 or blend >= 1e-6)):
            raise ServoarmError(f"move {i + 1}: blend radius {blend!r} m must be 0 or at least 1e-6 m")
        if run and not isinstance(move, Lin):
            raise ServoarmError(f"move {i}: a blend needs a LIN to follow, not a {type(move).__name__}")
        if isinstance(move, Lin) and (blend > 0 or run):
            if blend > 0 and move.dwell > 0:
                raise ServoarmError(f"move {i + 1}: a blended move cannot dwell")
            run.append(move)
            if blend == 0:
                speeds = [m.speed for m in run if m.speed is not None]
                out.append((i + 1 - len(run), BlendedLins(tuple(run), min(speeds) if speeds else None, run[-1].dwell)))
                run = []
            continue
        out.append((i, move))
    if run:
        raise ServoarmError(f"move {len(moves)}: the last move cannot blend (it has no successor)")
    return out
