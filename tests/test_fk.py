import numpy as np
import pytest

from conftest import BUNDLED
from servoarm.twin.paper import P0
from servoarm.kinematics.poses import Pose, rotation_angle


def test_fk_of_zero_is_p0(nj130):
    pose = nj130.fk(np.zeros(6))
    got = pose.xyzabc("paper")
    # P0 is printed to 5 digits: tolerances of the issue, 1e-5 m and 1e-4 rad.
    assert np.abs(got[:3] - P0[:3]).max() < 1e-5
    assert rotation_angle(Pose.from_xyzabc(P0, "paper").rotation, pose.rotation) < 1e-4
    # The exact value: a1 + d4 + d6 forward, d1 + a2 + a3 up, tool z along base x.
    assert np.allclose(pose.position, [0.40 + 0.7615773 + 0.21, 0, 0.55 + 0.86 + 0.21], atol=1e-15)
    assert np.allclose(pose.rotation[:, 2], [1, 0, 0], atol=1e-15)


def test_wrist_centre_of_the_reference_data(nj130):
    # comau-nj130-data.md 2.1: controller J = 0 puts the wrist centre at (190, 0, 2171.6) mm,
    # J3 = -90 deg at (1161.6, 0, 1620) mm.
    for controller, expected in (
        ([0, 0, 0, 0, 0, 0], [0.190, 0, 2.1716]),
        ([0, 0, -np.pi / 2, 0, 0, 0], [1.1616, 0, 1.620]),
    ):
        frames = nj130.frames(nj130.dh_from_controller(controller))
        assert np.allclose(frames[5][:3, 3], expected, atol=1e-4)


@pytest.mark.parametrize("name", BUNDLED)
def test_frames_chain_up_to_the_tcp(robots, name):
    robot = robots[name]
    q = np.random.default_rng(1).uniform(robot.lower, robot.upper)
    f = robot.frames(q)
    assert f.shape == (8, 4, 4)
    assert np.allclose(f[0], robot.base)
    assert np.allclose(f[7], f[6] @ robot.tool, atol=1e-15)
    assert np.allclose(f[7], robot.fk(q).matrix, atol=1e-15)


@pytest.mark.parametrize("name", BUNDLED)
def test_batch_fk_equals_single_fk(robots, name):
    robot = robots[name]
    q = np.random.default_rng(2).uniform(robot.lower, robot.upper, (50, 6))
    batch = robot.fk_batch(q)
    assert np.array_equal(batch, np.stack([robot.fk(x).matrix for x in q]))


def _log_rotation(r):
    """Rotation vector of r [rad]."""
    angle = rotation_angle(np.eye(3), r)
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return axis * (angle / (2 * np.sin(angle))) if angle > 1e-12 else axis / 2


@pytest.mark.parametrize("name", BUNDLED)
def test_jacobian_matches_finite_differences(robots, name):
    robot = robots[name]
    rng = np.random.default_rng(3)
    h = 1e-6
    for q in rng.uniform(robot.lower, robot.upper, (20, 6)):
        jac = robot.jacobian(q)
        fd = np.zeros((6, 6))
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = h
            tp, tm = robot.fk(q + dq), robot.fk(q - dq)
            fd[:3, i] = (tp.position - tm.position) / (2 * h)
            fd[3:, i] = _log_rotation(tp.rotation @ tm.rotation.T) / (2 * h)
        assert np.abs(jac - fd).max() < 1e-6
