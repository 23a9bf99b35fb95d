"""The UR closed form and the Newton-refined IK of calibrated (perturbed) robots: random joints ->
FK -> IK recovers them on every branch."""

import numpy as np
import pytest

from conftest import pose_errors, wrap
from servoarm import _core
from servoarm.io.errors import ServoarmError
from servoarm.model.robot import BRANCH_FLAGS, Robot, nominal_structure
from servoarm.model.robotfile import RobotSpec
from servoarm.studies.calibration_output import calibrated_robot_data

N = 3000
REFINED_TOL_M = 1e-11  # Newton stops at 1e-12 m / rad; FK of the result is rounded again
REFINED_TOL_RAD = 1e-11


def perturbed(robot: Robot, seed: int, length=1e-3, angle=1e-3) -> Robot:
    """The robot with every DH entry shifted by up to `length` [m] / `angle` [rad], as a
    calibration would find, written as a calibrated robot file (its structure named)."""
    rng = np.random.default_rng(seed)
    dh = robot.dh + rng.uniform(-1, 1, (6, 4)) * [length, length, angle, angle]
    data = calibrated_robot_data(robot, dh, robot.base, robot.tool)
    data["kinematics"]["structure"] = robot.structure or "opw"
    return Robot(RobotSpec.model_validate(data), f"{robot.name} perturbed")


def round_trip_every_branch(robot: Robot, q: np.ndarray, pos_tol: float, rot_tol: float) -> None:
    """Every usable branch of IK(FK(q)) reproduces the pose, and the branch that holds q recovers it."""
    t = robot.fk_batch(q)
    batch = robot.ik_batch(t, q)
    assert np.all(batch.reach == 0)
    usable = batch.usable
    pos_err, rot_err = pose_errors(robot.fk_batch(batch.q.reshape(-1, 6)).reshape(-1, 8, 4, 4), t[:, None])
    assert pos_err[usable].max() < pos_tol
    assert rot_err[usable].max() < rot_tol
    assert usable.sum(axis=1).min() >= 1
    joint_err = np.where(usable, np.abs(wrap(batch.q - q[:, None])).max(axis=2), np.inf).min(axis=1)
    assert np.median(joint_err) < 1e-10
    # Away from singularities (where joints are amplified), q itself is recovered: elbow and wrist
    # not within 0.1 of stretched or flat, the two shoulder solutions 0.1 rad apart.
    shoulder_gap = np.abs(wrap(batch.q[:, 0, 0] - batch.q[:, 4, 0]))
    regular = (np.abs(np.sin(q[:, 2])) > 0.1) & (np.abs(np.sin(q[:, 4])) > 0.1) & (shoulder_gap > 0.1)
    assert regular.mean() > 0.8
    assert joint_err[regular].max() < 1e-7


def test_ur10_is_not_opw_and_uses_its_closed_form(robots):
    ur10 = robots["ur10"]
    assert _core.analytic_ik_incompatibility(ur10.chain)  # not spherical: OPW does not apply
    assert ur10.ik_method == "ur closed form"


def test_ur10_round_trips_on_every_branch(robots):
    ur10 = robots["ur10"]
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, (N, 6))
    round_trip_every_branch(ur10, q, 1e-10, 1e-10)


def test_ur10_branch_flags_follow_their_definitions(robots):
    ur10 = robots["ur10"]
    q = np.random.default_rng(4).uniform(-np.pi, np.pi, (N, 6))
    branch, status = ur10.branches_of(q)
    flags = BRANCH_FLAGS[branch]
    regular = (status & 7) == 0
    # ELBOW +1 iff sin(theta3) > 0, FLIP +1 iff sin(theta5) <= 0 (theta offsets are 0).
    assert np.all(flags[regular, 1] == np.where(np.sin(q[regular, 2]) > 0, 1, -1))
    assert np.all(flags[regular, 2] == np.where(np.sin(q[regular, 4]) <= 0, 1, -1))
    # All 8 branches reach a pose well inside the workspace.
    batch = ur10.ik_batch(ur10.fk_batch(np.array([[0.3, -1.2, 1.4, -0.8, 1.1, 0.4]])))
    assert batch.usable.sum() == 8


def test_ur10_unreachable_poses_have_a_reason(robots):
    ur10 = robots["ur10"]
    far = np.eye(4)
    far[:3, 3] = [3.0, 0.0, 0.5]
    near_axis = np.eye(4)
    near_axis[:3, 3] = [0.0, 0.0, 0.9]  # wrist point inside the 164 mm lateral-offset cylinder
    assert ur10.ik(far).reach == "beyond_reach"
    assert ur10.ik(near_axis).reach == "inside_shoulder_offset"


@pytest.mark.parametrize("name", ["ur10", "comau-nj130"])
def test_refined_ik_of_perturbed_robots_round_trips(robots, name):
    robot = perturbed(robots[name], seed=11)
    assert robot.ik_method.endswith("refined by Newton")
    q = np.random.default_rng(5).uniform(np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi), (N // 3, 6))
    round_trip_every_branch(robot, q, REFINED_TOL_M, REFINED_TOL_RAD)


def test_refined_branches_keep_the_nominal_flags(robots):
    ur10 = robots["ur10"]
    calibrated = perturbed(ur10, seed=12)
    q = np.random.default_rng(6).uniform(-np.pi, np.pi, (500, 6))
    t = calibrated.fk_batch(q)
    exact, refined = ur10.ik_batch(t, q), calibrated.ik_batch(t, q)
    both = exact.usable & refined.usable
    # A 1 mm / 1 mrad change moves each branch's joints by little: the branches correspond.
    assert np.median(np.abs(wrap(exact.q - refined.q))[both]) < 5e-3


def test_far_from_structure_is_refused(robots):
    dh = robots["ur10"].dh.copy()
    dh[4, 0] = 0.05  # a5 of 50 mm: not a UR any more
    with pytest.raises(ServoarmError, match="DH row 5 a = 0.05 is too far from 0 for the 'ur' structure"):
        nominal_structure(dh, "ur", "test.yaml")
