import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import BUNDLED, make_robot, pose_errors, wrap
from servoarm import _core
from servoarm.io.errors import ServoarmError
from servoarm.twin.paper import P0_CONFIG, P1, P2
from servoarm.kinematics.poses import Pose
from servoarm.model.robot import BRANCH_FLAGS

N_ROUND_TRIPS = 100_000
POSE_TOL_M = 1e-9  # the tolerance for reproducing a pose
POSE_TOL_RAD = 1e-9
JOINT_TOL = 1e-8  # recovery of well-conditioned joints


def check_round_trips(robot, q, joint_tol=JOINT_TOL, reference=None):
    """IK of FK(q) holds q (mod 2*pi) among its usable solutions, and every solution that
    reaches the pose reproduces it. Returns the batch."""
    t = robot.fk_batch(q)
    batch = robot.ik_batch(t, reference)
    assert np.all(np.isfinite(batch.q))
    assert np.all(batch.reach == 0)
    reaching = (batch.status & _core.BRANCH_UNREACHABLE) == 0
    pos_err, rot_err = pose_errors(robot.fk_batch(batch.q.reshape(-1, 6)).reshape(-1, 8, 4, 4), t[:, None])
    assert pos_err[reaching].max() < POSE_TOL_M
    assert rot_err[reaching].max() < POSE_TOL_RAD
    assert np.all(robot.within_limits(batch.q[batch.usable]))
    joint_err = np.where(batch.usable, np.abs(wrap(batch.q - q[:, None])).max(axis=2), np.inf).min(axis=1)
    worst = int(np.argmax(joint_err))
    assert joint_err[worst] < joint_tol, f"q = {q[worst].tolist()} not recovered ({joint_err[worst]:.2e} rad)"
    return batch


@pytest.mark.parametrize("name", BUNDLED)
def test_random_round_trips(robots, name):
    robot = robots[name]
    q = np.random.default_rng(7).uniform(robot.lower, robot.upper, (N_ROUND_TRIPS, 6))
    check_round_trips(robot, q)


def test_ik_of_p0_in_its_configuration_is_zero(nj130):
    sols = nj130.ik(nj130.fk(np.zeros(6))).select(*P0_CONFIG).solutions
    assert len(sols) == 1
    assert np.abs(sols[0].joints).max() < 1e-9
    assert "wrist_singular" in sols[0].flags  # theta5 = 0 at P0


def test_ik_of_the_paper_path_ends(nj130):
    # DESIGN.md: IK(P1) ~ (0, 0, 20.00, 0, -20.00, 0) deg, IK(P2) ~ (90, 0.006, 20.06, 0, -20.06, 0) deg.
    for pose, expected in ((P1, [0, 0, 20.00, 0, -20.00, 0]), (P2, [90, 0.006, 20.06, 0, -20.06, 0])):
        sol = nj130.ik(Pose.from_xyzabc(pose, "paper")).select(*P0_CONFIG).solutions[0]
        assert np.allclose(np.degrees(sol.joints), expected, atol=0.005)
    p2 = nj130.ik(Pose.from_xyzabc(P2, "paper")).select(*P0_CONFIG).solutions[0]
    # The controller counts -90 deg (to the rounding of the printed C = 1.5708: 2e-4 deg).
    assert np.degrees(p2.controller_joints[0]) == pytest.approx(-90.0, abs=5e-4)


def test_configuration_flags_mean_what_the_paper_says():
    # ARM = -1 puts the wrist centre in front of axis 1 (on the side of the shoulder offset);
    # FLIP = +1 has sin(theta5) <= 0. Checked on every branch of random poses.
    robot = _wide_nj130()
    rng = np.random.default_rng(21)
    checked = 0
    for q in rng.uniform(robot.lower, robot.upper, (300, 6)):
        for sol in robot.ik(robot.fk(q), include_unusable=True).solutions:
            if "branch_unreachable" in sol.flags or sol.flags:
                continue  # flags are undefined at singularities
            f = robot.frames(sol.joints)
            shoulder, elbow, wrist = f[1][:3, 3], f[2][:3, 3], f[4][:3, 3]
            forward = f[1][:3, 0]  # x1: the direction of the shoulder offset a1
            assert np.sign(forward @ wrist) == -sol.arm
            # Side view of the arm plane, the wrist centre's side of axis 1 to the right: ELBOW = -1
            # has the elbow left of the line from shoulder to wrist centre (above it when the
            # line runs to the right).
            toward = np.sign(forward @ wrist) * forward
            line, offset = wrist - shoulder, elbow - shoulder
            left = (line @ toward) * offset[2] - line[2] * (offset @ toward)
            assert np.sign(left) == -sol.elbow
            assert np.sign(np.sin(sol.joints[4])) == -sol.flip
            checked += 1
    assert checked > 1000


def test_wrist_singularity_gives_a_continuous_choice(nj130):
    rng = np.random.default_rng(11)
    q = rng.uniform(nj130.lower, nj130.upper, (2000, 6))
    for theta5 in (0.0, 1e-14, -1e-14):
        q[:, 4] = theta5
        batch = check_round_trips(nj130, q, joint_tol=np.inf, reference=q)
        # The free angle theta4 is kept from the reference, so the reference comes back.
        got, index = batch.nearest()
        assert np.all(index >= 0)
        assert np.abs(got - q).max() < 1e-8
        assert np.all(batch.status[np.arange(len(q)), index] & _core.WRIST_SINGULAR)


@pytest.mark.parametrize("theta5", [1e-9, -1e-9, 1e-6, -1e-6, 1e-4])
def test_near_wrist_singularity(nj130, theta5):
    q = np.random.default_rng(12).uniform(nj130.lower, nj130.upper, (2000, 6))
    q[:, 4] = theta5
    batch = check_round_trips(nj130, q, joint_tol=np.inf)
    # theta1..3 and theta5 stay exact; theta4 and theta6 alone are ill-conditioned here.
    err = np.where(batch.usable[..., None], np.abs(wrap(batch.q - q[:, None])), np.inf)[..., [0, 1, 2, 4]]
    assert err.max(axis=2).min(axis=1).max() < 1e-8


def _wide_nj130():
    """comau-nj130 kinematics with J3 free to pass the stretched elbow."""
    d = 0.7615773
    return make_robot(
        {
            "dh": [
                {"a": 0.40, "d": 0.55, "alpha": -np.pi / 2},
                {"a": 0.86, "d": 0, "alpha": 0, "theta_offset": -np.pi / 2},
                {"a": 0.21, "d": 0, "alpha": -np.pi / 2},
                {"a": 0, "d": d, "alpha": np.pi / 2},
                {"a": 0, "d": 0, "alpha": -np.pi / 2},
                {"a": 0, "d": 0.21, "alpha": 0},
            ]
        }
    )


@pytest.mark.parametrize("delta,tol", [(0.0, 1e-6), (1e-9, 1e-6), (-1e-9, 1e-6), (1e-6, 1e-8), (-1e-6, 1e-8)])
def test_stretched_elbow(delta, tol):
    robot = _wide_nj130()
    stretched = -np.arctan2(0.7615773, 0.21)  # forearm in line with the upper arm
    rng = np.random.default_rng(13)
    q = rng.uniform(robot.lower, robot.upper, (2000, 6))
    q[:, 2] = stretched + delta
    q[:, 4] = rng.choice([-1, 1], 2000) * rng.uniform(0.3, 2.8, 2000)  # away from the wrist singularity
    # The wrist centre fixes the elbow angle gamma only to ~sqrt(2 eps) = 2e-8 rad at gamma = 0
    # (its distance from the shoulder changes with gamma^2), and to ~eps / |gamma| beside it.
    batch = check_round_trips(robot, q, joint_tol=tol, reference=q)
    if delta == 0.0:
        _, index = batch.nearest()
        assert np.all(batch.status[np.arange(len(q)), index] & _core.ELBOW_SINGULAR)
        # The two ELBOW branches of the stretched ARM branch coincide.
        arm_plus = index >= 4
        pairs = np.where(arm_plus[:, None], [[4, 5, 6, 7]], [[0, 1, 2, 3]])
        first = np.take_along_axis(batch.q, pairs[:, :2, None], axis=1)
        second = np.take_along_axis(batch.q, pairs[:, 2:, None], axis=1)
        assert np.abs(first - second).max() < 1e-6


def test_shoulder_singularity_keeps_theta1_of_the_reference(nj130):
    r = Pose.from_xyzabc([0, 0, 0, 0, np.pi, 0], "paper").rotation  # tool pointing down
    flange_z = r @ np.linalg.inv(nj130.tool[:3, :3]) @ [0, 0, 1]
    wrist_centre = np.array([0.0, 0.0, 1.8])
    pose = Pose(wrist_centre + 0.21 * flange_z, r)
    reference = np.array([0.7, 0, 0, 0, -0.3, 0])
    result = nj130.ik(pose, reference=reference, include_unusable=True)
    assert result.reach == "reachable"
    reaching = [s for s in result.solutions if "branch_unreachable" not in s.flags]
    assert reaching and all("shoulder_singular" in s.flags for s in reaching)
    assert {round(s.joints[0], 12) for s in reaching if s.arm == -1} == {0.7}
    for s in reaching:
        err = nj130.fk(s.joints).distance(pose)
        assert err[0] < POSE_TOL_M and err[1] < POSE_TOL_RAD


def test_unreachable_poses_give_a_status_not_nan(nj130):
    far = nj130.ik(Pose.from_xyzabc([5, 0, 1, 0, np.pi / 2, 0], "paper"))
    assert far.reach == "beyond_reach" and far.solutions == []
    # An arm without shoulder offset whose forearm is shorter than its upper arm, with the wrist
    # centre on the shoulder: inside the folded arm's reach.
    short = make_robot(
        {
            "opw": {
                "opw_kinematics_geometric_parameters": {
                    "a1": 0,
                    "a2": 0,
                    "b": 0,
                    "c1": 0.5,
                    "c2": 0.8,
                    "c3": 0.3,
                    "c4": 0.1,
                }
            }
        }
    )
    inside = short.ik(Pose([0, 0, 0.5 - 0.1], np.diag([1.0, -1.0, -1.0])))
    assert inside.reach == "inside_reach" and inside.solutions == []
    batch = nj130.ik_batch(np.stack([Pose.from_xyzabc([5, 0, 1, 0, 0, 0], "paper").matrix] * 3))
    assert np.all(batch.reach == 1) and np.all(batch.q == 0) and np.all(batch.status == _core.BRANCH_UNREACHABLE)
    q, index = batch.nearest()
    assert np.all(index == -1) and np.all(q == 0)


def test_no_branch_reaches_though_each_fails_differently():
    # The front shoulder is too close to the wrist centre, the back one too far from it.
    robot = make_robot(
        {
            "opw": {
                "opw_kinematics_geometric_parameters": {
                    "a1": 0.5,
                    "a2": 0,
                    "b": 0,
                    "c1": 0.6,
                    "c2": 0.8,
                    "c3": 0.3,
                    "c4": 0.1,
                }
            }
        }
    )
    result = robot.ik(Pose([0.7, 0.0, 0.7], np.eye(3)))
    assert result.reach == "inside_reach" and result.solutions == []


def test_alpha_must_be_a_quarter_turn_exactly():
    # Table 3 as printed: alpha in radians to 6 decimals, 3.3e-7 rad off pi/2. The closed form
    # would miss poses by ~1e-6 m, so the numerical solver takes over.
    rows = [
        {"a": 0.40, "d": 0.55, "alpha": -1.570796},
        {"a": 0.86, "d": 0, "alpha": 0, "theta_offset": -np.pi / 2},
        {"a": 0.21, "d": 0, "alpha": -1.570796},
        {"a": 0, "d": 0.7615773, "alpha": 1.570796},
        {"a": 0, "d": 0, "alpha": -1.570796},
        {"a": 0, "d": 0.21, "alpha": 0},
    ]
    robot = make_robot({"dh": rows})
    assert not robot.analytic and robot.analytic_ik_reason.startswith("DH row 1: alpha")
    target = robot.fk([0.1, 0.2, 0.3, 0.4, -0.5, 0.6])
    sol = robot.ik(target).solutions[0]
    err = robot.fk(sol.joints).distance(target)
    assert err[0] < 1e-10 and err[1] < 1e-10


def test_zero_length_forearm_is_not_analytic():
    robot = make_robot(
        {
            "dh": [
                {"a": 0.4, "d": 0.5, "alpha": -np.pi / 2},
                {"a": 0.8, "d": 0, "alpha": 0},
                {"a": 0, "d": 0, "alpha": -np.pi / 2},
                {"a": 0, "d": 0, "alpha": np.pi / 2},
                {"a": 0, "d": 0, "alpha": -np.pi / 2},
                {"a": 0, "d": 0.2, "alpha": 0},
            ]
        }
    )
    assert not robot.analytic and "forearm" in robot.analytic_ik_reason


def test_turns_of_joints_with_many_turns():
    h = np.pi / 2
    robot = make_robot(
        {
            "dh": [
                {"a": 0.4, "d": 0.5, "alpha": -h},
                {"a": 0.8, "d": 0, "alpha": 0},
                {"a": 0.1, "d": 0, "alpha": -h},
                {"a": 0, "d": 0.7, "alpha": h},
                {"a": 0, "d": 0, "alpha": -h},
                {"a": 0, "d": 0.2, "alpha": 0},
            ]
        },
        lower=[-np.pi] * 5 + [-100.0],
        upper=[np.pi] * 5 + [100.0],
    )
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 95.0])
    for reference, expected in (
        (q, 95.0),
        (np.r_[q[:5], 9e3], 95.0 + 2 * np.pi * np.floor((100 - 95) / (2 * np.pi))),
        (np.r_[q[:5], -9e3], 95.0 - 2 * np.pi * np.floor((95 + 100) / (2 * np.pi))),
    ):
        sol = robot.ik(robot.fk(q), reference=reference).select(arm=-1, elbow=-1, flip=-1).solutions[0]
        assert abs(sol.joints[5] - expected) < 1e-9


def test_ik_takes_one_pose_and_checks_it(nj130):
    t = nj130.fk(np.zeros(6)).matrix
    with pytest.raises(ServoarmError, match=r"shape \(2, 4, 4\) is not \(4, 4\)"):
        nj130.ik(np.stack([t, t]))
    bad = t.copy()
    bad[3] = [5, 5, 5, 7]
    with pytest.raises(ServoarmError, match="last row"):
        nj130.ik(bad)
    with pytest.raises(ServoarmError, match="reference: 3 rows for 2 poses"):
        nj130.ik_batch(np.stack([t, t]), np.zeros((3, 6)))
    with pytest.raises(ServoarmError, match=r"shape \(2, 6\) is not \(6,\)"):
        nj130.fk(np.zeros((2, 6)))


def test_inside_the_shoulder_offset():
    robot = make_robot(
        {
            "opw": {
                "opw_kinematics_geometric_parameters": {
                    "a1": 0.2,
                    "a2": -0.1,
                    "b": 0.15,
                    "c1": 0.5,
                    "c2": 0.7,
                    "c3": 0.8,
                    "c4": 0.1,
                }
            }
        }
    )
    pose = Pose([0.01, 0.0, 1.2], np.eye(3))
    assert robot.ik(pose).reach == "inside_shoulder_offset"


def test_joint_limits_filter_and_full_turns(nj130):
    # J6 ranges over +-720 deg: the solution keeps the turn nearest the reference.
    q = np.array([0.3, 0.2, 0.1, 0.4, -0.5, np.radians(500)])
    sol = nj130.ik(nj130.fk(q), reference=q).nearest()
    assert np.abs(sol.joints - q).max() < 1e-9
    # Without a reference the turn nearest 0 comes back.
    same_branch = nj130.ik(nj130.fk(q)).select(arm=sol.arm, elbow=sol.elbow, flip=sol.flip).solutions[0]
    assert np.abs(same_branch.joints[5] - (np.radians(500) - 2 * np.pi)) < 1e-9
    # A pose whose only solutions break a joint limit has no usable solution.
    robot = _wide_nj130()
    tight = make_robot(
        {"dh": robot.spec.kinematics.model_dump()["dh"]},
        lower=[-np.pi, 0.25, 0.15, -np.pi, 0.6, -np.pi],
        upper=[np.pi, 0.35, 0.25, np.pi, 2.0, np.pi],
    )
    pose = tight.fk([0, 0.3, 0.2, 0, 0.5, 0])  # theta5 = +-0.5 by FLIP; the limits allow neither
    result = tight.ik(pose, include_unusable=True)
    assert result.reach == "reachable" and not any(s.usable for s in result.solutions)
    assert tight.ik(pose).solutions == []
    assert any("out_of_limits" in s.flags for s in result.solutions)


def test_branch_flags_are_in_the_documented_order(nj130):
    result = nj130.ik(Pose.from_xyzabc(P1, "paper"), include_unusable=True)
    assert [(s.arm, s.elbow, s.flip) for s in result.solutions] == [tuple(f) for f in BRANCH_FLAGS]


sign = st.sampled_from([-1, 1])
length = st.floats(0.05, 1.5)


@settings(max_examples=60, deadline=None)
@given(
    a1=st.floats(-0.5, 0.5),
    a2=st.floats(-0.3, 0.3),
    b=st.floats(-0.3, 0.3),
    c1=length,
    c2=length,
    c3=length,
    c4=st.floats(0.0, 0.3),
    signs=st.lists(sign, min_size=6, max_size=6),
    offsets=st.lists(st.floats(-np.pi, np.pi), min_size=6, max_size=6),
)
def test_round_trips_for_random_ortho_parallel_robots(a1, a2, b, c1, c2, c3, c4, signs, offsets):
    robot = make_robot(
        {
            "opw": {
                "opw_kinematics_geometric_parameters": {
                    "a1": a1,
                    "a2": a2,
                    "b": b,
                    "c1": c1,
                    "c2": c2,
                    "c3": c3,
                    "c4": c4,
                },
                "opw_kinematics_joint_offsets": offsets,
                "opw_kinematics_joint_sign_corrections": signs,
            }
        }
    )
    q = np.random.default_rng(5).uniform(robot.lower, robot.upper, (3000, 6))
    # Samples right at the stretched or folded elbow recover less exactly (see test_stretched_elbow).
    check_round_trips(robot, q, joint_tol=1e-6)


@settings(max_examples=40, deadline=None)
@given(
    alpha_signs=st.lists(sign, min_size=5, max_size=5),
    d2=st.floats(-0.2, 0.2),
    d3=st.floats(-0.2, 0.2),
    offsets=st.lists(st.floats(-np.pi, np.pi), min_size=6, max_size=6),
)
def test_round_trips_for_any_dh_axis_directions(alpha_signs, d2, d3, offsets):
    h = np.pi / 2
    s1, s3, s4, s5, s6 = alpha_signs
    robot = make_robot(
        {
            "dh": [
                {"a": 0.3, "d": 0.6, "alpha": s1 * h, "theta_offset": offsets[0]},
                {"a": 0.9, "d": d2, "alpha": 0, "theta_offset": offsets[1]},
                {"a": 0.15, "d": d3, "alpha": s3 * h, "theta_offset": offsets[2]},
                {"a": 0, "d": 0.8, "alpha": s4 * h, "theta_offset": offsets[3]},
                {"a": 0, "d": 0, "alpha": s5 * h, "theta_offset": offsets[4]},
                {"a": 0, "d": 0.2, "alpha": (s6 + 1) * h / 2, "theta_offset": offsets[5]},
            ]
        },
        tool={"position": [0.05, -0.02, 0.3], "rotation": {"angle_set": "zyz", "angles": [0.3, 0.2, 0.1]}},
        base={"position": [1, 2, 0.5], "rotation": {"angle_set": "kuka", "angles": [0.5, 0, 0]}},
    )
    assert robot.analytic
    q = np.random.default_rng(6).uniform(robot.lower, robot.upper, (3000, 6))
    check_round_trips(robot, q, joint_tol=1e-6)


def test_numeric_ik_covers_chains_outside_the_class(nj130):
    dh = nj130.spec.kinematics.model_dump()["dh"]
    dh[3]["a"] = 0.05  # an offset wrist: not spherical
    robot = make_robot(
        {"dh": [{k: (np.radians(v) if k in ("alpha", "theta_offset") else v) for k, v in r.items()} for r in dh]}
    )
    assert not robot.analytic and "DH row 4: a = 0.05" in robot.analytic_ik_reason
    rng = np.random.default_rng(8)
    for q in rng.uniform(-1, 1, (20, 6)):
        target = robot.fk(q)
        q_sol, converged, iterations, pos_err, rot_err = robot.ik_numeric(target, q + rng.normal(0, 0.1, 6))
        assert converged and pos_err < 1e-10 and rot_err < 1e-10
        err = robot.fk(q_sol).distance(target)
        assert err[0] < 1e-10 and err[1] < 1e-10
    result = robot.ik(robot.fk([0.2, 0.1, 0.3, 0.1, 0.6, -0.2]))
    assert result.reach == "reachable" and len(result.solutions) == 1 and result.solutions[0].arm is None


def test_one_pose_is_named_as_one(nj130):
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(ServoarmError, match=r"^pose: has a non-finite value"):
        nj130.ik(bad)
    with pytest.raises(ServoarmError, match=r"^poses: has a non-finite value"):
        nj130.ik_batch(bad[None])
