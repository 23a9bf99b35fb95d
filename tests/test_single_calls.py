"""Robot.fk, Robot.jacobian, Robot.ik and Pose take one C++ call for float64 arrays (any strides;
servoarm._core's fk_single, jacobian_single, SingleIK, pose_parts_are_proper) and convert
anything else that numpy makes real numbers of (lists, other dtypes) to such arrays for the same
call; what fails the C++ checks takes the general Python path, which refuses it with the reason
(or, near a tolerance, takes it). All must give identical results and the same errors."""

import numpy as np
import pytest

from conftest import BUNDLED
from servoarm.io.errors import ServoarmError
from servoarm.kinematics.poses import ORTHONORMAL_TOLERANCE, Pose


def random_joints(robot, n, seed):
    return np.random.default_rng(seed).uniform(robot.lower, robot.upper, (n, 6))


def analytic_robot_and_joints(robots, name, n, seed):
    """The bundled robot `name` and n random joint vectors inside its limits; the test is skipped
    for a robot with only the numerical IK (it has one path and no branches)."""
    robot = robots[name]
    if not robot.analytic:
        pytest.skip("numerical IK: one path, no branches")
    return robot, random_joints(robot, n, seed)


def same_solutions(a, b):
    assert a.reach == b.reach
    assert np.array_equal(a.reference, b.reference)
    assert len(a.solutions) == len(b.solutions)
    for s, t in zip(a.solutions, b.solutions):
        assert np.array_equal(s.joints, t.joints) and np.array_equal(s.controller_joints, t.controller_joints)
        assert (s.arm, s.elbow, s.flip, s.flags) == (t.arm, t.elbow, t.flip, t.flags)


@pytest.mark.parametrize("name", BUNDLED)
def test_fk_and_jacobian_of_arrays_equal_the_general_path(robots, name):
    robot = robots[name]
    for q in random_joints(robot, 200, 1):
        pose, general = robot.fk(q), robot.chain.tcp(q)  # the chain's own FK, without the single call
        assert np.array_equal(pose.position, general[:3, 3]) and np.array_equal(pose.rotation, general[:3, :3])
        for converted in (q.tolist(), tuple(q)):
            other = robot.fk(converted)
            assert np.array_equal(pose.position, other.position) and np.array_equal(pose.rotation, other.rotation)
            assert np.array_equal(robot.jacobian(q), robot.jacobian(converted))
        assert np.array_equal(robot.jacobian(q), robot.chain.jacobian(q))
    q32 = random_joints(robot, 1, 4)[0].astype(np.float32)
    assert np.array_equal(robot.fk(q32).rotation, robot.fk(q32.astype(np.float64)).rotation)
    strided = np.repeat(random_joints(robot, 1, 2), 2, axis=0).T.ravel()[::2]  # a (6,) view with stride 16 bytes
    assert np.array_equal(robot.fk(strided).rotation, robot.fk(strided.copy()).rotation)


@pytest.mark.parametrize("name", BUNDLED)
def test_ik_of_poses_and_arrays_equals_the_general_path(robots, name):
    robot, q = analytic_robot_and_joints(robots, name, 100, 3)
    for k, qk in enumerate(q):
        pose = robot.fk(qk)
        reference = None if k % 2 else q[(k + 1) % len(q)]
        converted = robot.ik(
            pose.matrix.tolist(), None if reference is None else tuple(reference), include_unusable=k % 3 == 0
        )
        same_solutions(robot.ik(pose, reference, include_unusable=k % 3 == 0), converted)
        same_solutions(robot.ik(pose.matrix, reference, include_unusable=k % 3 == 0), converted)
        # A (1, 4, 4) pose takes the general path; the single call must give what it gives.
        general = robot.ik(pose.matrix[None], reference, include_unusable=k % 3 == 0)
        same_solutions(robot.ik(pose.matrix, reference, include_unusable=k % 3 == 0), general)
    unreachable = Pose(np.array([9.0, 0.0, 0.0]), np.eye(3))
    same_solutions(robot.ik(unreachable), robot.ik(unreachable.matrix.tolist()))
    assert robot.ik(unreachable).reach == "beyond_reach"


def test_bad_single_inputs_get_the_general_paths_errors(robots):
    robot = robots["comau-nj130"]
    with pytest.raises(ServoarmError, match="q: has a non-finite value"):
        robot.fk(np.array([0.0, np.nan, 0, 0, 0, 0]))
    with pytest.raises(ServoarmError, match="beyond"):
        robot.jacobian(np.array([0.0, 2e4, 0, 0, 0, 0]))
    with pytest.raises(ServoarmError, match="shape"):
        robot.fk(np.zeros(5))
    t = robot.fk(np.zeros(6)).matrix
    t[3, 0] = 1e-9
    with pytest.raises(ServoarmError, match="last row"):
        robot.ik(t)
    t = robot.fk(np.zeros(6)).matrix
    t[0, 0] += 1e-5  # orthonormality error 2e-5 > 1e-6
    with pytest.raises(ServoarmError, match="not a rotation matrix"):
        robot.ik(t)
    with pytest.raises(ServoarmError, match="reference: has a non-finite value"):
        robot.ik(robot.fk(np.zeros(6)), np.full(6, np.inf))
    with pytest.raises(ServoarmError, match="not a rotation matrix"):
        Pose(np.zeros(3), -np.eye(3))  # determinant -1
    with pytest.raises(ServoarmError, match="position: has a non-finite value"):
        Pose(np.array([0.0, np.inf, 0.0]), np.eye(3))
    # The same inputs as lists, which are converted first, and what converts to no array.
    with pytest.raises(ServoarmError, match="q: has a non-finite value"):
        robot.fk([0.0, np.nan, 0, 0, 0, 0])
    with pytest.raises(ServoarmError, match="beyond"):
        robot.jacobian([0.0, 2e4, 0, 0, 0, 0])
    with pytest.raises(ServoarmError, match=r"shape \(5,\)"):
        robot.jacobian([0.0] * 5)
    with pytest.raises(ServoarmError, match="is not a vector of 6 joint angles"):
        robot.fk([0.0, "x", 0, 0, 0, 0])
    with pytest.raises(ServoarmError, match="not a rotation matrix"):
        Pose([0, 0, 0], (-np.eye(3)).tolist())
    with pytest.raises(ServoarmError, match="rotation: shape"):
        Pose([0, 0, 0], [[1, 0], [0, 1]])


@pytest.mark.parametrize(
    "value",
    [None, [10**400, 0, 0, 0, 0, 0], [1j, 0, 0, 0, 0, 0], ["0.5"] * 6, np.zeros(6, "m8[s]"), "abcdef"],
    ids=["None", "too large", "complex", "strings", "timedelta", "a string"],
)
def test_what_is_no_real_numbers_is_refused_with_a_message(robots, value):
    """Values that numpy would turn into floats only by dropping or inventing a part (the
    imaginary part, a unit, the parsing of a string) or not at all are refused, naming the argument."""
    robot = robots["comau-nj130"]
    ik_reference = [] if value is None else [lambda v: robot.ik(robot.fk(np.zeros(6)), v)]  # None: no reference
    for call in [robot.fk, robot.jacobian, *ik_reference]:
        with pytest.raises(ServoarmError, match=r"^(q|reference): .*(not a vector of 6 joint angles|shape)"):
            call(value)
    with pytest.raises(ServoarmError, match=r"^position: .*(not an array of numbers|shape)"):
        Pose(value if value is None or np.ndim(value) != 1 else np.asarray(value)[:3], np.eye(3))
    deep = [0.0]
    for _ in range(100_000):
        deep = [deep]
    with pytest.raises(ServoarmError, match="^q: "):
        robot.fk(deep)


def test_pose_checks_agree_at_the_tolerance():
    # Orthonormality errors just inside and outside the tolerance: the C++ check and Python's agree
    # (the C++ side refers close calls to Python, so only Python's answer counts).
    for error, accepted in ((0.5 * ORTHONORMAL_TOLERANCE, True), (2.0 * ORTHONORMAL_TOLERANCE, False)):
        r = np.eye(3)
        r[0, 0] = np.sqrt(1.0 + error)  # r^T r - I has the entry `error`
        if accepted:
            assert np.array_equal(Pose(np.zeros(3), r).rotation, Pose(np.zeros(3).tolist(), r.tolist()).rotation)
        else:
            with pytest.raises(ServoarmError, match="orthonormality error"):
                Pose(np.zeros(3), r)


def test_an_ik_result_is_read_only_and_makes_its_solutions_once(robots):
    robot = robots["comau-nj130"]
    result = robot.ik(robot.fk(np.array([0.3, 0.4, 0.5, 0.6, -0.7, 0.8])))
    assert result.solutions is result.solutions and len(result.solutions) == 2
    for s in result.solutions:
        assert np.array_equal(s.controller_joints, robot.controller_from_dh(s.joints))
        assert (
            np.abs(robot.fk(s.joints).matrix - robot.fk(np.array([0.3, 0.4, 0.5, 0.6, -0.7, 0.8])).matrix).max() < 1e-12
        )
    assert np.array_equal(result.reference, np.zeros(6))
    with pytest.raises(AttributeError, match="read-only"):
        result.reach = "beyond_reach"


@pytest.mark.parametrize("name", BUNDLED)
def test_select_and_nearest_give_what_the_solution_objects_give(robots, name):
    # select and nearest work on the solver's arrays until the solutions are read; the same
    # answers as from the IKSolution objects.
    robot, q = analytic_robot_and_joints(robots, name, 60, 5)
    for k, qk in enumerate(q):
        reference = q[(k + 7) % len(q)]
        for include_unusable in (False, True):
            for flags in ((None, None, None), (-1, None, None), (1, -1, None), (-1, 1, 1), (1, 1, -1)):
                fresh = robot.ik(robot.fk(qk), reference, include_unusable=include_unusable).select(*flags)
                a = fresh.nearest()  # before its solutions are read
                read = robot.ik(robot.fk(qk), reference, include_unusable=include_unusable)
                read.solutions  # noqa: B018 -- made now: select and nearest then go through the objects
                read = read.select(*flags)
                b = read.nearest()
                same_solutions(fresh, read)
                assert (a is None) == (b is None)
                if a is not None:
                    assert np.array_equal(a.joints, b.joints) and (a.arm, a.elbow, a.flip) == (b.arm, b.elbow, b.flip)


def test_an_ik_result_keeps_its_own_reference(nj130):
    p1 = nj130.fk(np.array([0.1, -0.5, 0.3, 0.2, 0.6, -0.1]))
    reference = np.array([0.1, -0.5, 0.3, 0.2, 0.6, -0.1])
    result = nj130.ik(p1, reference)
    nearest = result.nearest().joints.copy()
    reference[:] = [3.0, 0.0, 0.0, 3.0, 0.0, 3.0]  # the caller reuses its array
    assert np.array_equal(result.reference, [0.1, -0.5, 0.3, 0.2, 0.6, -0.1])
    assert np.array_equal(result.nearest().joints, nearest)
