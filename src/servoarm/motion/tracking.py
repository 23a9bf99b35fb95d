"""IK tracking, the second step of the planner: a segment sampled every T_Ax, its poses through
the IK with configuration continuity (or its joints through FK), with the derivatives of the
joints; and why the IK could not follow, where it could not.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..io.errors import ServoarmError
from ..io.signals import interpolate_columns
from ..kinematics.poses import Pose
from .plan import joint_derivatives
from .segments import Segment

if TYPE_CHECKING:
    from .planner import Planner


class TrackingJump(ServoarmError):
    """The IK would jump between two samples: the move passes (near) a singularity too fast."""


def sample(planner: Planner, segment: Segment, t: np.ndarray) -> dict:
    """The segment at the grid times t (n,) [s]: a dict of arrays t, s, s_dot, s_ddot, move,
    pose (n, 4, 4), q, qd, qdd, qddd (n, 6) [rad, rad/s, ...], branch, status, cartesian (and
    reference for a JointPath that has one). A ServoarmError (TrackingJump where slowing down
    may help) where the IK cannot follow a Cartesian path."""
    s, sd, sdd, sddd = segment.profile.sample(t - segment.t_start)
    if segment.samples is not None:
        return _sample_joint_path(planner, segment, t, s, sd, sdd)
    if segment.delta is not None:
        d = segment.delta
        q = segment.q_start + s[:, None] * d
        poses = planner.robot.fk_batch(q)
        branch, status = planner.robot.branches_of(q, poses)
        out = dict(
            q=q,
            qd=sd[:, None] * d,
            qdd=sdd[:, None] * d,
            qddd=sddd[:, None] * d,
            pose=poses,
            branch=branch,
            status=status,
            cartesian=np.zeros(len(t), bool),
        )
    else:
        poses = segment.path.poses(s)
        q, branch, status, solved = planner.robot.ik_track(
            np.ascontiguousarray(poses), segment.q_start, planner.max_step
        )
        if solved < len(poses):
            _tracking_failure(
                planner, segment, t[solved], s[solved], poses[solved], q[solved - 1] if solved else segment.q_start
            )
        qd, qdd, qddd = joint_derivatives(q, planner.T)
        out = dict(
            q=q, qd=qd, qdd=qdd, qddd=qddd, pose=poses, branch=branch, status=status, cartesian=np.ones(len(t), bool)
        )
    out.update(t=t, s=s, s_dot=sd, s_ddot=sdd, move=np.full(len(t), segment.index))
    return out


def _sample_joint_path(planner: Planner, segment: Segment, t, s, sd, sdd) -> dict:
    """A JointPath's targets at times t: linear between its samples (exact on its grid)."""
    given = segment.samples
    index = s / planner.T
    grid = np.arange(len(given.joints))

    def at(x):
        return interpolate_columns(index, grid, x)

    q = at(given.joints)
    qd, qdd, qddd = joint_derivatives(q, planner.T)
    poses = planner.robot.fk_batch(q)
    branch, status = planner.robot.branches_of(q, poses)
    out = dict(
        q=q,
        qd=qd,
        qdd=qdd,
        qddd=qddd,
        pose=poses,
        branch=branch,
        status=status,
        cartesian=np.zeros(len(t), bool),
        t=t,
        s=s,
        s_dot=sd,
        s_ddot=sdd,
        move=np.full(len(t), segment.index),
    )
    if given.reference is not None:
        out["reference"] = at(given.reference)
    return out


def end_joints(planner: Planner, segment: Segment, piece: dict) -> np.ndarray:
    """The joints at the move's exact end, continuing from its last sample."""
    if segment.delta is not None:
        return segment.q_start + segment.delta
    if segment.samples is not None:
        return segment.samples.joints[-1]
    before = piece["q"][piece["t"] <= segment.t_end + 1e-12][-1]
    pose = segment.path.poses(np.array([segment.profile.length]))
    q, _, _, solved = planner.robot.ik_track(np.ascontiguousarray(pose), before, planner.max_step)
    return q[0] if solved else before


def _tracking_failure(planner: Planner, segment: Segment, t: float, s: float, pose: np.ndarray, q_prev: np.ndarray):
    """Raise why the IK could not follow the path at this sample."""
    where = f"move {segment.index + 1} at t = {t:.4f} s (s = {s:.6g})"
    shown = Pose.from_matrix(pose).xyzabc("paper").round(6).tolist()
    result = planner.robot.ik(pose, reference=q_prev, include_unusable=True)
    if result.reach != "reachable":
        raise ServoarmError(
            f"{where}: the pose {shown} (paper angle set) is out of reach ({result.reach}): "
            "the path leaves the workspace"
        )
    continuous = min(result.solutions, key=lambda x: float(np.sum((x.joints - q_prev) ** 2)))
    if "out_of_limits" in continuous.flags:
        r = planner.robot
        j = int(np.argmax((continuous.joints < r.lower - 1e-9) | (continuous.joints > r.upper + 1e-9)))
        raise ServoarmError(
            f"{where}: joint {r.joint_names[j]} would leave its range "
            f"[{np.degrees(r.lower[j]):.3f}, {np.degrees(r.upper[j]):.3f}] deg (at "
            f"{np.degrees(continuous.joints[j]):.3f} deg) to follow the path"
        )
    nearest = result.nearest()
    if nearest is None:
        raise ServoarmError(f"{where}: the pose {shown} (paper angle set) has no IK solution inside the joint limits")
    jump = np.abs(nearest.joints - q_prev)
    j = int(np.argmax(jump))
    why = f" ({', '.join(nearest.flags)})" if nearest.flags else ""
    raise TrackingJump(
        f"{where}: joint {planner.robot.joint_names[j]} would jump by {np.degrees(jump[j]):.2f} deg in "
        f"one sample to follow the path{why}; it passes (near) a singularity too fast"
    )
