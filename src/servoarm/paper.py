"""The paper's results, reproduced: each value computed by servoarm beside the paper's own.

Values from Schleinitz et al., "Modelling of a 6DoF Robot with Integration of a Controller
Structure for Investigating Trajectories and Kinematic Parameters" (section 4).
Poses are [X, Y, Z (m), A, B, C (rad)] in the paper's angle set, R = Rz(C) Ry(B) Rx(A).
"""

from __future__ import annotations

import numpy as np

from .poses import Pose, rotation_angle
from .robot import Robot

ROBOT = "comau-nj130"
P0 = np.array([1.37158, 0.0, 1.62, 0.0, 1.5708, 0.0])
P1 = np.array([1.3975, 0.0, 1.3469, 0.0, 1.5708, 0.0])
P2 = np.array([0.0, 1.3975, 1.346, 0.0, 1.5708, 1.5708])
# The configuration of the zero pose (ARM, ELBOW, FLIP); see robot.IKSolution.
P0_CONFIG = (-1, -1, 1)
# Table 4: motor torques [Nm] at the gearbox inputs, holding P0.
TABLE4_SIMULATION = [0.0, -6.0, -5.741, 0.0, -1.572, 0.0]
TABLE4_ROBOT = [0.1, -5.89, -5.94, 0.0, -1.52, 0.02]


def pose_difference(a: np.ndarray, b: Pose) -> dict:
    """Position distance [m] and rotation angle [rad] between pose row `a` (paper set) and `b`."""
    target = Pose.from_xyzabc(a, "paper")
    return {"position_m": float(np.linalg.norm(b.position - target.position)),
            "rotation_rad": float(rotation_angle(target.rotation, b.rotation))}


# The paper gives no speed for its P1 -> P2 move; servoarm runs it at this path speed.
PAPER_MOVE_SPEED = 0.5  # m/s
PAPER_DEVIATION_MM = {"x": 0.3, "y": 0.3}


def joints_at(robot: Robot, pose) -> np.ndarray:
    """The DH joints [rad] of a paper pose row [X Y Z A B C] in the configuration of P0."""
    return robot.ik(Pose.from_xyzabc(pose, "paper")).select(*P0_CONFIG).solutions[0].joints


def paper_move(robot: Robot, preset: str = "consistent") -> dict:
    """The P1 -> P2 LIN through the closed loop: deviation of the actual from the target TCP at
    equal times [mm] per base axis, and in orientation [deg]. Controllers tuned by `preset`, with
    speed and torque feedforward and the speed setpoint interpolated."""
    from .setpoints import CartesianLimits, Lin, Planner
    from .simulate import SimulationOptions, simulate
    from .tuning import tune_robot

    plan = Planner(robot, CartesianLimits(speed=PAPER_MOVE_SPEED)).plan([Lin(Pose.from_xyzabc(P2, "paper"))],
                                                                          joints_at(robot, P1))
    options = SimulationOptions(velocity_feedforward=1.0, torque_feedforward=1.0, fine_interpolation=True,
                                settle_time=0.5)
    result = simulate(robot, tune_robot(robot, preset), plan.q, options, v_targets=plan.qd, a_targets=plan.qdd)
    target, actual = robot.fk_batch(result.q_ref), robot.fk_batch(result.q)
    gap = np.abs(actual[:, :3, 3] - target[:, :3, 3]).max(axis=0) * 1e3
    turn = float(np.degrees(rotation_angle(target[:, :3, :3], actual[:, :3, :3]).max()))
    return {"preset": preset, "path_speed_m_s": PAPER_MOVE_SPEED, "duration_s": float(plan.t[-1]),
            "max_deviation_mm": {"x": float(gap[0]), "y": float(gap[1]), "z": float(gap[2])},
            "max_orientation_deviation_deg": turn, "paper_max_deviation_mm": PAPER_DEVIATION_MM}


def reproduce(robot: Robot | None = None) -> dict:
    """The paper's kinematic results as a JSON-ready dict (SI units, radians)."""
    robot = robot or Robot.load(ROBOT)
    fk0 = robot.fk(np.zeros(6))
    result = {
        "robot": robot.name,
        "angle_set": "paper",
        "fk_zero": fk0.xyzabc("paper").tolist(),
        "fk_zero_paper": P0.tolist(),
        "fk_zero_difference": pose_difference(P0, fk0),
    }
    # P0 is printed to 5 digits; its exact value is FK(0), so IK(P0) is taken of that.
    for name, pose in (("p0", fk0.xyzabc("paper")), ("p1", P1), ("p2", P2)):
        found = robot.ik(Pose.from_xyzabc(pose, "paper")).select(*P0_CONFIG).solutions
        if not found:
            result[f"ik_{name}"] = None
            continue
        q = found[0].joints
        result[f"ik_{name}"] = q.tolist()
        result[f"ik_{name}_controller"] = found[0].controller_joints.tolist()
        result[f"ik_{name}_fk_difference"] = pose_difference(pose, robot.fk(q))
    result["ik_p0_paper"] = [0.0] * 6
    if robot.dynamics is not None:
        from .tuning import tune_robot
        result["controller"] = {"axes": [a.to_dict() for a in tune_robot(robot, "paper")]}
        result["holding_torque_p0"] = robot.dynamics.motor_holding_torque(np.zeros(6)).tolist()
        result["holding_torque_p0_paper_simulation"] = TABLE4_SIMULATION
        result["holding_torque_p0_paper_robot"] = TABLE4_ROBOT
        result["trajectory"] = paper_move(robot)
    return result
