"""Inverse kinematics as a user would call it from other PyPI packages, one pose at a time:
each solver takes a target TCP pose (4, 4) in the world frame [m] and a seed joint vector (DH
angles [rad], the URDF's), and returns joint angles [rad] or None.

The numeric solvers get the same model: Robotics Toolbox for Python a DHRobot of the robot's DH
table (bench/peers.py), ikpy and Pinocchio the URDF that servoarm.model.urdf writes (with the TCP as
its last link). py-opw-kinematics is analytic and returns all branches; the one nearest the
seed is taken, as servoarm does with a reference.

Each solver has `call(target, seed)`, the solver's own call as a user makes it (what the
benchmark times), and `answer(raw, seed)`, which turns its raw result into the joint vector or
None (the bench's own post-processing: picking a branch, mapping angles, untimed).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np


class Solver:
    """The solvers whose raw result is already the answer."""

    def answer(self, raw, seed):
        return raw


class ServoarmIK(Solver):
    """servoarm's analytic IK, Robot.ik with the seed as reference, the nearest usable solution."""

    name = "servoarm (Robot.ik)"

    def __init__(self, robot):
        self.robot = robot

    def call(self, target, seed):
        return self.robot.ik(target, reference=seed)

    def answer(self, raw, seed):
        best = raw.nearest()
        return None if best is None else best.joints


class RTBIK(Solver):
    """Robotics Toolbox for Python: DHRobot.ik_LM (Levenberg-Marquardt in C++, Chan's damping),
    30 iterations per search, up to 100 searches (random restarts), residual E < 1e-14 (E = e^T e
    / 2 of the pose error e), joint limits respected. tool=np.eye(4) on purpose: the DHRobot's
    ETS already ends with its tool, and ik_LM's default (the robot's tool) puts it on twice
    (roboticstoolbox-python 1.5.0), which turns a tool like Rz(180 deg) into a wrong answer with
    success=True."""

    name = "Robotics Toolbox for Python (ik_LM)"

    def __init__(self, robot):
        from peers import RTBPlant

        self.robot = RTBPlant(robot).robot
        self.robot.qlim = np.array([robot.lower, robot.upper])

    def call(self, target, seed):
        s = self.robot.ik_LM(target, q0=seed, tol=1e-14, tool=np.eye(4))
        return np.array(s.q, float) if s.success else None


class IkpyIK(Solver):
    """ikpy: Chain.from_urdf_file of the exported URDF (joints 1..6 active, the base, flange and
    TCP links fixed), inverse_kinematics_frame with orientation_mode="all" (scipy's
    least_squares); joint bounds from the URDF."""

    name = "ikpy (inverse_kinematics_frame)"

    def __init__(self, robot):
        import ikpy.chain
        from servoarm.model.urdf import export_urdf

        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"{robot.name}.urdf"
            export_urdf(robot, path)
            self.chain = ikpy.chain.Chain.from_urdf_file(
                str(path), base_elements=["base_link"], active_links_mask=[False] + [True] * 6 + [False, False]
            )

    def call(self, target, seed):
        q = self.chain.inverse_kinematics_frame(
            target, initial_position=np.r_[0.0, seed, 0.0, 0.0], orientation_mode="all"
        )
        return np.array(q[1:7], float)


class PinocchioIK(Solver):
    """Pinocchio's Python bindings on the exported URDF: the damped-least-squares loop of
    Pinocchio's inverse-kinematics example (error log6 of the TCP frame in its own frame, the
    frame Jacobian through Jlog6), with a full step (the example's 0.1 needs ten times the
    iterations), damping 1e-6, stop at |error| < 1e-10 or after 100 iterations. The result is
    turned by whole turns into the joint range, nearest the seed."""

    name = "Pinocchio DLS loop (Python)"
    TOLERANCE = 1e-10
    ITERATIONS = 100
    DAMPING = 1e-6

    def __init__(self, robot):
        import pinocchio as pin
        from servoarm.model.urdf import urdf_text

        self.pin = pin
        self.model = pin.buildModelFromXML(urdf_text(robot))
        self.data = self.model.createData()
        self.tcp = self.model.getFrameId("tcp")
        self.lower, self.upper = robot.lower, robot.upper

    def call(self, target, seed):
        pin, model, data = self.pin, self.model, self.data
        goal = pin.SE3(target[:3, :3], target[:3, 3])
        q = np.array(seed, float)
        for _ in range(self.ITERATIONS):
            pin.framesForwardKinematics(model, data, q)
            error_frame = goal.actInv(data.oMf[self.tcp])  # TCP in the goal frame
            err = pin.log6(error_frame).vector
            if np.linalg.norm(err) < self.TOLERANCE:
                return wrap_near(q, seed, self.lower, self.upper)
            J = pin.Jlog6(error_frame) @ pin.computeFrameJacobian(model, data, q, self.tcp, pin.LOCAL)
            q = q - J.T @ np.linalg.solve(J @ J.T + self.DAMPING * np.eye(6), err)
        return None


def opw_peer():
    """py-opw-kinematics' Robot of comau-nj130: its OPW set of comau-nj130-data.md 2.2 (c3 = d4 of
    Table 3), radians and metres (ImportError if the package is missing)."""
    from py_opw_kinematics import _internal as opw

    model = opw.KinematicModel(
        a1=0.4,
        a2=-0.21,
        b=0.0,
        c1=0.55,
        c2=0.86,
        c3=0.7615773,
        c4=0.21,
        offsets=(0, 0, 0, 0, 0, 0),
        flip_axes=(True, False, True, True, False, True),
    )
    return opw.Robot(model, degrees=False)


class OpwIK(Solver):
    """py-opw-kinematics (Rust, analytic): Robot.inverse of one pose, all branches, the one
    nearest the seed (controller angles of the OPW model, mapped to DH angles)."""

    name = "py-opw-kinematics (inverse)"

    def __init__(self, robot):
        self.peer, self.robot = opw_peer(), robot

    def call(self, target, seed):
        return self.peer.inverse(target)  # the target is a C-contiguous float64 (4, 4) array

    def answer(self, found, seed):
        if not found:
            return None
        dh = self.robot.dh_from_controller(np.array(found, float))
        dh = np.array([wrap_near(q, seed, self.robot.lower, self.robot.upper) for q in dh])
        inside = self.robot.within_limits(dh)
        if not inside.any():
            return None
        dh = dh[inside]
        return dh[np.argmin(np.abs(dh - seed).max(axis=1))]


def wrap_near(q: np.ndarray, seed: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """q [rad], each angle turned by whole turns to the one nearest the seed inside [lower, upper]
    (an angle no turn brings inside is left as it is)."""
    near = q + 2 * np.pi * np.round((seed - q) / (2 * np.pi))
    candidates = np.stack([near, near - 2 * np.pi, near + 2 * np.pi])
    inside = (candidates >= lower) & (candidates <= upper)
    first = np.argmax(inside, axis=0)
    return np.where(inside.any(axis=0), candidates[first, np.arange(len(q))], q)


SOLVERS = {"servoarm": ServoarmIK, "rtb": RTBIK, "ikpy": IkpyIK, "pinocchio": PinocchioIK, "opw": OpwIK}
