"""Segment building, the first step of the planner: each move (or run of blended LINs) becomes
a Segment, a rest-to-rest profile of its path parameter s under the limits, slowed by a factor,
with what maps s to poses (Cartesian moves) or joints (PTP, joint paths).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Optional

import numpy as np

from ..io.errors import ServoarmError
from ..kinematics.poses import Pose
from ..model.robot import BRANCH_FLAGS
from .moves import BlendedLins, Circ, JointPath, Lin, PathMove, Ptp
from .paths import BlendedPath, CartesianPath, CircPath, LinPath, PolylinePath
from .profiles import Profile, make_profile

if TYPE_CHECKING:
    from .planner import Planner


@dataclass(frozen=True)
class Segment:
    """One planned move: its profile over s, how s maps to poses or joints, and its end joints."""

    index: int
    profile: Profile
    t_start: float
    dwell: float
    q_start: np.ndarray
    path: Optional[CartesianPath] = None  # Cartesian moves
    delta: Optional[np.ndarray] = None  # PTP: q = q_start + s * delta
    samples: Optional[JointPath] = None  # a JointPath: q interpolated at s / T_Ax (s in s)

    @property
    def t_end(self) -> float:
        return self.t_start + self.profile.duration


def build_segment(planner: Planner, index: int, move, t0: float, q_start: np.ndarray, slow: float) -> Segment:
    """The segment of `move` (a move of servoarm.motion.moves, or BlendedLins) for `planner`.

    Parameters
    ----------
    planner : Planner
        Gives the robot, the Cartesian limits, the profile kind, T_Ax and the joint jerk limits.
    index : int
        The move's place in the task (0-based), for messages.
    move
        The move; its target is checked (a Pose in reach, joints inside the limits).
    t0 : float
        Start time of the move [s].
    q_start : (6,) array
        DH joints at the start [rad].
    slow : float
        How many times slower than its limits allow the move runs (1: not slowed).

    Returns
    -------
    Segment
    """
    if isinstance(move, JointPath):
        return _joint_path_segment(planner, index, move, t0, q_start, slow)
    if isinstance(move, Ptp):
        if (move.to is None) == (move.joints is None):
            raise ServoarmError(f"move {index + 1}: a Ptp needs either 'to' (a Pose) or 'joints'")
        q_end = (
            planner.robot.checked_joints(move.joints, f"move {index + 1} joints", single=True)
            if move.joints is not None
            else _in_configuration(planner, move.to, q_start, index)
        )
        if not np.all(planner.robot.within_limits(q_end)):
            raise ServoarmError(
                f"move {index + 1}: target joints {np.degrees(q_end).round(3).tolist()} deg are "
                "outside the joint limits"
            )
        if not (isinstance(move.speed_factor, (int, float)) and 0 < move.speed_factor <= 1):
            raise ServoarmError(f"move {index + 1}: speed_factor {move.speed_factor!r} must lie in (0, 1]")
        delta = q_end - q_start
        span = np.abs(delta)
        moving = span > 1e-15
        f = move.speed_factor / slow
        if np.any(moving):  # s in [0, 1]: the tightest joint sets the limits of s, so all arrive together
            profile = make_profile(
                planner.profile,
                1.0,
                np.min(f * planner.robot.velocity[moving] / span[moving]),
                np.min(f**2 * planner.robot.acceleration[moving] / span[moving]),
                np.min(f**3 * planner.jerk[moving] / span[moving]),
            )
        else:
            profile = make_profile(planner.profile, 0.0, 1.0, 1.0, 1.0)
        return Segment(index, profile, t0, move.dwell, q_start, delta=delta)
    start = planner.robot.fk(q_start)
    for target in (
        [m.to for m in move.lins]
        if isinstance(move, BlendedLins)
        else [move.to]
        if isinstance(move, (Lin, Circ))
        else []
    ):
        if not isinstance(target, Pose):
            raise ServoarmError(f"move {index + 1}: 'to' must be a Pose, not {type(target).__name__}")
        reach = planner.robot.ik(target).reach
        if reach != "reachable":
            raise ServoarmError(
                f"move {index + 1}: the target {target.xyzabc('paper').round(6).tolist()} (paper "
                f"angle set) is out of reach ({reach})"
            )
    speed = move.speed
    if speed is not None and not (isinstance(speed, (int, float)) and np.isfinite(speed) and speed > 0):
        raise ServoarmError(f"move {index + 1}: speed {speed!r} m/s must be positive")
    if isinstance(move, PathMove):
        poses = planner.robot.checked_poses(move.poses)
        if move.times is not None:
            if len(poses) < 2:
                raise ServoarmError(f"move {index + 1}: a path with times needs at least 2 poses, it has {len(poses)}")
            return Segment(
                index,
                _stamped_profile(index, poses, move.times, start, slow),
                t0,
                move.dwell,
                q_start,
                path=PolylinePath(poses),
            )
        gap = start.distance(Pose.from_matrix(poses[0]))
        if gap[0] <= 1e-9:  # the path begins at the TCP: do not count its first pose twice
            poses = poses[1:]
        if len(poses) == 0:
            raise ServoarmError(f"move {index + 1}: the path's only pose is where the TCP already is; nothing to move")
        path = PolylinePath(np.concatenate([start.matrix[None], poses]))
    elif isinstance(move, BlendedLins):
        path = BlendedPath(start, [m.to for m in move.lins], [m.blend for m in move.lins])
    elif isinstance(move, Lin):
        path = LinPath(start, move.to)
    else:
        via = np.asarray(move.via, float)
        if via.shape != (3,) or not np.all(np.isfinite(via)):
            raise ServoarmError(f"move {index + 1}: the CIRC's via point must be 3 finite values [m]")
        path = CircPath(start, via, move.to)
    v, a, j = path.parameter_limits(planner.limits, speed)
    length = path.length if path.length > 1e-12 else path.angle
    return Segment(
        index,
        make_profile(planner.profile, length, v / slow, a / slow**2, j / slow**3),
        t0,
        move.dwell,
        q_start,
        path=path,
    )


def _joint_path_segment(planner: Planner, index, move: JointPath, t0, q_start, slow) -> Segment:
    """Joint targets followed as given (s is the time into the move, stretched by `slow`)."""
    what = f"move {index + 1}"
    q = planner.robot.checked_joints(move.joints, f"{what} joints")
    if q.ndim != 2 or len(q) < 2:
        raise ServoarmError(f"{what}: a JointPath needs at least 2 joint vectors, (N, 6)")
    reference = None
    if move.reference is not None:
        reference = planner.robot.checked_joints(move.reference, f"{what} reference")
        if reference.shape != q.shape:
            raise ServoarmError(f"{what}: the reference has shape {reference.shape}, the joints {q.shape}")
    gap = np.abs(q[0] - q_start).max()
    if gap > 1e-9:
        raise ServoarmError(
            f"{what}: the joint targets start {np.degrees(gap):.3g} deg away from the current "
            "joints; start the task there (start: joints) or move there first"
        )
    outside = ~planner.robot.within_limits(q)
    if np.any(outside):
        k = int(np.argmax(outside))
        raise ServoarmError(
            f"{what}: joint targets {np.degrees(q[k]).round(3).tolist()} deg at sample {k} are outside the joint limits"
        )
    length = (len(q) - 1) * planner.T
    profile = Profile(length, np.array([length * slow]), np.zeros(1), np.zeros(1), np.array([1.0 / slow]), np.zeros(1))
    return Segment(index, profile, t0, move.dwell, q_start, samples=JointPath(q, reference, move.dwell))


def _stamped_profile(index, poses: np.ndarray, times, start: Pose, slow: float) -> Profile:
    """A time-stamped path is followed as stamped (stretched by `slow`): constant speed between
    the stamps, its first stamp at the start of the move. It must begin at the current pose."""
    times = np.asarray(times, float)
    if times.shape != (len(poses),) or len(poses) < 2:
        raise ServoarmError(f"move {index + 1}: a time-stamped path needs at least 2 poses, each with a time")
    if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
        raise ServoarmError(f"move {index + 1}: the time stamps must be finite and increase")
    gap = start.distance(Pose.from_matrix(poses[0]))
    if gap[0] > 1e-6 or gap[1] > 1e-6:
        raise ServoarmError(
            f"move {index + 1}: the time-stamped path starts {gap[0]:.3g} m and {gap[1]:.3g} rad "
            "away from the TCP; move there first (a LIN to its first pose)"
        )
    path = PolylinePath(poses)
    durations = np.diff(times) * slow
    return Profile(
        path.length,
        durations,
        np.zeros(len(durations)),
        path.s_points[:-1],
        np.diff(path.s_points) / durations,
        np.zeros(len(durations)),
    )


def _in_configuration(planner: Planner, pose: Pose, q_ref, index):
    """The IK of a PTP target in the configuration of q_ref (its ARM, ELBOW, FLIP), nearest."""
    if not isinstance(pose, Pose):
        raise ServoarmError(f"move {index + 1}: 'to' must be a Pose, not {type(pose).__name__}")
    flags = BRANCH_FLAGS[int(planner.robot.branches_of(q_ref)[0][0])]
    result = planner.robot.ik(pose, reference=q_ref)
    sol = result.select(*flags).nearest()
    if sol is None:
        raise ServoarmError(
            f"move {index + 1}: the target {pose.xyzabc('paper').round(6).tolist()} (paper angle "
            f"set) has no IK solution in the configuration {tuple(int(x) for x in flags)} of the "
            "start inside the joint limits"
        )
    return sol.joints
