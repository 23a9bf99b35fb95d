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
        result["holding_torque_p0"] = robot.dynamics.motor_holding_torque(np.zeros(6)).tolist()
        result["holding_torque_p0_paper_simulation"] = TABLE4_SIMULATION
        result["holding_torque_p0_paper_robot"] = TABLE4_ROBOT
    return result
