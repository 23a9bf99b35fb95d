"""The planner: a sequence of moves for one robot planned into setpoints every T_Ax. Each move
goes through segment building (servoarm.motion.segments), IK tracking (tracking), and where it
breaks a joint limit through time warping (warping) or joint-limit fitting (limits); the pieces
are assembled into a Plan (plan).

Units: m, rad, s. A move's geometry is a path with a scalar parameter s (arc length [m] for
LIN, CIRC and paths; the rotation angle [rad] for a pure reorientation; the fraction 0..1 of the
joint move for PTP). A rest-to-rest profile moves s under its limits; Ruckig gives the
time-optimal jerk-limited one, "trapezoid" the acceleration-limited one.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..io.errors import ServoarmError
from ..model.robot import Robot
from .limits import joint_jerk_limits, joint_limit_factor
from .moves import CartesianLimits, JointPath, group_blends
from .plan import MAX_SAMPLES, Plan, assemble
from .profiles import PROFILES
from .segments import build_segment
from .tracking import TrackingJump, end_joints, sample
from .warping import slow_where_needed


class Planner:
    """Plans a sequence of moves for one robot, sampled every T_Ax of its drives (4 ms if none).

    Parameters
    ----------
    robot : servoarm.model.robot.Robot
        A robot with a closed-form IK; its joint limits (speed, acceleration, jerk) are kept.
    limits : CartesianLimits
        The path moves' limits.
    profile : str
        "ruckig" (time-optimal, jerk-limited), "trapezoid" (acceleration-limited) or "quintic".
    on_joint_limit : str
        "slow" slows a Cartesian move down where it breaks a joint speed, acceleration or jerk
        limit (its profile warped in time), else, or where the IK cannot follow, the whole move
        (its profile limits scaled down); "refuse" raises an error that names the joint, the
        limit and the place on the path.
    """

    def __init__(
        self,
        robot: Robot,
        limits: CartesianLimits = CartesianLimits(),
        profile: str = "ruckig",
        on_joint_limit: str = "slow",
    ):
        if profile not in PROFILES:
            raise ServoarmError(f"profile {profile!r} is unknown; allowed: {', '.join(PROFILES)}")
        if on_joint_limit not in ("slow", "refuse"):
            raise ServoarmError(f"on_joint_limit {on_joint_limit!r} is unknown; allowed: slow, refuse")
        if not robot.analytic:
            raise ServoarmError(f"robot {robot.name}: planning needs the analytic IK ({robot.analytic_ik_reason})")
        for name in ("speed", "acceleration", "jerk", "orientation_speed"):
            value = getattr(limits, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ServoarmError(f"Cartesian limit {name} = {value!r} must be positive")
        self.robot, self.limits, self.profile, self.on_joint_limit = robot, limits, profile, on_joint_limit
        self.T = robot.dynamics.sample_times.position if robot.dynamics else 4e-3
        self.jerk = joint_jerk_limits(robot)
        # A joint step beyond four samples at full speed means the IK left the continuous branch.
        self.max_step = float(4 * np.max(robot.velocity) * self.T)

    def plan(self, moves: Sequence, start) -> Plan:
        """Plan `moves` from the DH joint vector `start`.

        Parameters
        ----------
        moves : sequence of Lin, Circ, Ptp, PathMove or JointPath
            The moves in their order; runs of LINs with a blend radius become one curve.
        start : (6,) array
            DH joint angles at the start [rad], inside the joint limits.

        Returns
        -------
        Plan
            The setpoints every T_Ax, with the events met (slow-downs, singularities,
            configuration changes).
        """
        q_now = self.robot.checked_joints(start, "start", single=True)
        if not np.all(self.robot.within_limits(q_now)):
            raise ServoarmError(f"start joints {np.degrees(q_now).round(3).tolist()} deg are outside the joint limits")
        grouped = group_blends(moves)
        samples, events, t0 = [], [], 0.0
        for number, (index, move) in enumerate(grouped):
            last = number == len(grouped) - 1
            slow = 1.0
            for attempt in range(8):
                segment = build_segment(self, index, move, t0, q_now, slow)
                # The grid points of this move and of its dwell (and, for the last, one at its end).
                end = segment.t_end + move.dwell
                k1 = np.ceil(end / self.T - 1e-9) if last else np.floor(end / self.T + 1e-9)
                k0 = np.ceil(t0 / self.T - 1e-9) + 0.0  # + 0.0: ceil(-1e-9) is -0.0, which files print as -0
                if k1 - k0 > MAX_SAMPLES:
                    raise ServoarmError(
                        f"move {index + 1}: {k1 - k0:.3g} setpoints (more than {MAX_SAMPLES:.0e}); "
                        "it lasts too long at this sample time"
                    )
                try:
                    piece = sample(self, segment, np.arange(k0, k1 + 1) * self.T)
                except TrackingJump as exc:
                    if self.on_joint_limit == "refuse" or attempt == 7:
                        raise ServoarmError(str(exc)) from None
                    slow *= 2.0
                    continue
                # Given joint targets are held to the drives' limits, not to the planner's jerk.
                factor = joint_limit_factor(
                    self, index, piece, exact_scaling=attempt == 0, check_jerk=not isinstance(move, JointPath)
                )
                if factor == 1.0:
                    break
                local = slow_where_needed(self, segment, piece, k0, last) if slow == 1.0 else None
                if local is not None:
                    segment, piece = local
                    events.append(
                        f"move {index + 1} slowed down where needed (up to {segment.profile.k.max():.3f} "
                        "times) to keep the joint limits"
                    )
                    end = segment.t_end + move.dwell
                    break
                slow *= factor
            else:
                raise ServoarmError(f"move {index + 1}: slowing it down {slow:.3g} times did not keep the joint limits")
            if slow > 1.0:
                events.append(f"move {index + 1} slowed down {slow:.3f} times to keep the joint limits")
            samples.append(piece)
            q_now = end_joints(self, segment, piece)
            t0 = end
        return assemble(self.robot, samples, events)
