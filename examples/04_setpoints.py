"""Plan the paper's LIN from P1 to P2 and a few more moves, then drive the closed loop with the
joint targets. Run: python examples/04_setpoints.py"""

import numpy as np

from servoarm.twin.paper import P0_CONFIG, P1, P2
from servoarm.kinematics.poses import Pose
from servoarm.model.robot import Robot
from servoarm.motion.moves import CartesianLimits, Circ, Lin, Ptp
from servoarm.motion.planner import Planner
from servoarm.drives.simulate import SimulationOptions, simulate

robot = Robot.load("comau-nj130")
p1, p2 = Pose.from_xyzabc(P1, "paper"), Pose.from_xyzabc(P2, "paper")
start = robot.ik(p1).select(*P0_CONFIG).solutions[0].joints

planner = Planner(robot, CartesianLimits(speed=0.5, acceleration=2.0, jerk=20.0))
plan = planner.plan(
    [
        Lin(p2, dwell=0.2),
        Circ(np.array([1.0, 1.0, 1.5]), p1),
        Ptp(joints=np.radians([0, 10, 30, 0, -40, 0]), speed_factor=0.5),
    ],
    start,
)
print(f"{len(plan.t)} setpoints over {plan.t[-1]:.2f} s; events: {plan.events or 'none'}")
print("peak joint speeds [deg/s]:", np.degrees(np.abs(plan.qd).max(axis=0)).round(1))
print("theta1 at the end of the LIN [deg]:", np.degrees(plan.q[plan.move == 0][-1, 0]).round(3))

result = simulate(robot, None, plan.q, SimulationOptions(velocity_feedforward=1.0, settle_time=0.2), v_targets=plan.qd)
tcp_target, tcp_actual = robot.fk_batch(result.q_ref), robot.fk_batch(result.q)
gap = np.linalg.norm(tcp_target[:, :3, 3] - tcp_actual[:, :3, 3], axis=1)
print(f"largest TCP deviation from the target at equal times: {gap.max() * 1e3:.4f} mm")
