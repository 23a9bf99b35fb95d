"""The setpoint generator: the paper's LIN move, profiles against Ruckig, limits on random moves,
CIRC geometry, task files and CSV paths, the plan CLI."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ruckig import InputParameter, Ruckig, Trajectory

from servoarm.cli.main import main
from servoarm.io.errors import ServoarmError
from servoarm.twin.paper import P0_CONFIG, P1, P2
from servoarm.kinematics.poses import Pose
from servoarm.motion import planner as planner_module
from servoarm.motion.moves import CartesianLimits, Circ, Lin, PathMove, Ptp
from servoarm.motion.planner import Planner
from servoarm.motion.profiles import ruckig_profile, trapezoid_profile
from servoarm.motion.segments import build_segment
from servoarm.motion.task import read_task

P1_POSE, P2_POSE = Pose.from_xyzabc(P1, "paper"), Pose.from_xyzabc(P2, "paper")


def start_at_p1(robot):
    return robot.ik(P1_POSE).select(*P0_CONFIG).solutions[0].joints


def assert_within_joint_limits(robot, plan, planner, slack=1.0 + 1e-9):
    assert np.all(robot.within_limits(plan.q))
    assert np.all(np.abs(plan.qd) <= robot.velocity * slack)
    assert np.all(np.abs(plan.qdd) <= robot.acceleration * slack)
    assert np.all(np.abs(plan.qddd) <= planner.jerk * slack)


def test_the_papers_lin_move(nj130):
    planner = Planner(nj130, CartesianLimits(speed=0.5))
    plan = planner.plan([Lin(P2_POSE)], start_at_p1(nj130))
    p = plan.pose[:, :3, 3]
    a, b = P1_POSE.position, P2_POSE.position
    d = (b - a) / np.linalg.norm(b - a)
    assert np.linalg.norm(np.cross(p - a, d), axis=1).max() < 1e-9  # on the straight line
    turned = plan.pose[:, :3, :3] @ P1_POSE.rotation.T
    assert np.abs(turned[:, :, 2] - [0, 0, 1]).max() < 1e-12  # a turn about the base z axis
    assert np.abs(plan.pose[0] - P1_POSE.matrix).max() < 1e-12  # exact end poses
    assert np.abs(plan.pose[-1] - P2_POSE.matrix).max() < 1e-12
    tcp = nj130.fk_batch(plan.q)  # the joints give the poses
    assert np.abs(tcp - plan.pose).max() < 1e-9
    assert np.degrees(plan.q[0, 0]) == pytest.approx(0, abs=1e-9)
    assert np.degrees(plan.q[-1, 0]) == pytest.approx(90, abs=5e-4)  # C = 1.5708 is rounded
    assert np.degrees(nj130.controller_from_dh(plan.q[-1])[0]) == pytest.approx(-90, abs=5e-4)
    assert np.all(np.diff(plan.q[:, 0]) >= -1e-12)  # theta1 turns one way
    assert plan.s_dot.max() <= 0.5 + 1e-12 and plan.events == []  # no slow-down, no flips
    assert np.all(plan.configuration == P0_CONFIG)
    assert_within_joint_limits(nj130, plan, planner)
    assert np.allclose(np.diff(plan.t), 4e-3)


def test_single_axis_profiles_last_as_ruckig_computes(nj130):
    planner = Planner(nj130)
    for j, span in ((0, 1.2), (3, -2.0), (5, 0.3)):
        target = np.zeros(6)
        target[j] = span
        segment = build_segment(planner, 0, Ptp(joints=target), 0.0, np.zeros(6), 1.0)
        inp = InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [span]
        inp.max_velocity, inp.max_acceleration = [nj130.velocity[j]], [nj130.acceleration[j]]
        inp.max_jerk = [nj130.jerk[j]]
        traj = Trajectory(1)
        Ruckig(1).calculate(inp, traj)
        assert segment.profile.duration == pytest.approx(traj.duration, rel=1e-12)


def test_trapezoid_profile():
    p = trapezoid_profile(2.0, 1.0, 4.0)
    assert p.duration == pytest.approx(2.0 / 1.0 + 1.0 / 4.0)
    t = np.linspace(0, p.duration, 10001)
    s, v, a, _ = p.sample(t)
    assert s[-1] == 2.0 and np.abs(v).max() <= 1.0 + 1e-12 and np.abs(a).max() <= 4.0
    assert np.abs(np.diff(s)).max() < 1e-3  # continuous
    short = trapezoid_profile(0.01, 1.0, 4.0)  # the top speed is not reached: a triangle
    assert short.duration == pytest.approx(2 * np.sqrt(0.01 / 4.0))


def test_quintic_profile_meets_its_tightest_limit():
    from servoarm.motion.profiles import quintic_profile

    for v, a, j in ((0.5, 100, 1e4), (100, 1.0, 1e4), (100, 100, 5.0)):
        p = quintic_profile(1.0, v, a, j)
        t = np.linspace(0, p.duration, 200001)
        s, sd, sdd, sddd = p.sample(t)
        peaks = (np.abs(sd).max() / v, np.abs(sdd).max() / a, np.abs(sddd).max() / j)
        assert max(peaks) == pytest.approx(1.0, rel=1e-4) and s[-1] == pytest.approx(1.0)  # sampled peaks


def test_profiles_sample_exactly():
    p = ruckig_profile(1.0, 0.5, 1.0, 5.0)
    t = np.linspace(-0.1, p.duration + 0.1, 2001)
    s, v, a, j = p.sample(t)
    assert s[0] == 0 and s[-1] == 1.0 and v[-1] == 0 and a[-1] == 0
    # The samples are consistent derivatives of each other.
    dt = t[1] - t[0]
    assert np.abs(np.gradient(s, dt)[5:-5] - v[5:-5]).max() < 1e-3
    assert np.abs(v).max() <= 0.5 + 1e-12 and np.abs(a).max() <= 1.0 + 1e-12 and np.abs(j).max() <= 5.0 + 1e-12


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6),
    st.floats(0.1, 1.0),
    st.sampled_from(["ruckig", "trapezoid", "quintic"]),
)
def test_random_ptp_moves_keep_the_limits_and_arrive(target, factor, profile):
    from servoarm.model.robot import Robot

    robot = Robot.load("comau-nj130")
    planner = Planner(robot, profile=profile)
    goal = np.clip(np.array(target), robot.lower, robot.upper)
    plan = planner.plan([Ptp(joints=goal, speed_factor=factor)], np.zeros(6))
    assert np.abs(plan.q[-1] - goal).max() < 1e-12
    assert np.all(np.abs(plan.qd) <= factor * robot.velocity * (1 + 1e-9))
    assert np.all(np.abs(plan.qdd) <= factor**2 * robot.acceleration * (1 + 1e-9))
    if profile != "trapezoid":  # its jerk is impulses, not sampled
        assert np.all(np.abs(plan.qddd) <= factor**3 * planner.jerk * (1 + 1e-9))


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3), st.floats(-0.5, 0.5), st.floats(0.05, 2.0))
def test_random_lin_moves_keep_the_limits_and_arrive(offset, turn, speed):
    from servoarm.model.robot import Robot

    robot = Robot.load("comau-nj130")
    planner = Planner(robot, CartesianLimits(speed=speed, acceleration=3.0, jerk=30.0))
    start = start_at_p1(robot)
    here = robot.fk(start)
    rz = Pose([0, 0, 0], Pose.from_xyzabc([0, 0, 0, 0, 0, turn], "paper").rotation)
    target = Pose(here.position + offset, (rz @ here).rotation)
    try:
        plan = planner.plan([Lin(target)], start)
    except ServoarmError as exc:  # lines through the wrist singularity are refused, saying so
        assert "would jump" in str(exc) and "singularity" in str(exc)
        return
    assert np.abs(plan.pose[-1] - target.matrix).max() < 1e-12
    pure_turn = np.linalg.norm(offset) <= 1e-12  # then s is the angle, under the orientation speed 1 rad/s
    assert plan.s_dot.max() <= (1.0 if pure_turn else speed) * (1 + 1e-9)
    # Joint derivatives are differences of samples: the joint check uses the same ones.
    assert_within_joint_limits(robot, plan, planner, slack=1.0 + 1e-6)


def test_a_move_too_fast_for_the_joints_is_slowed_or_refused(nj130):
    fast = CartesianLimits(speed=5.0, acceleration=50.0, jerk=500.0)
    plan = Planner(nj130, fast).plan([Lin(P2_POSE)], start_at_p1(nj130))
    assert any("slowed down" in e for e in plan.events)
    assert_within_joint_limits(nj130, plan, Planner(nj130, fast), slack=1.0 + 1e-6)
    with pytest.raises(
        ServoarmError, match=r"move 1 at t = .* joint J\d (speed|acceleration|jerk) .* exceeds its limit"
    ):
        Planner(nj130, fast, on_joint_limit="refuse").plan([Lin(P2_POSE)], start_at_p1(nj130))


def test_unreachable_paths_are_refused(nj130):
    far = Pose(P1_POSE.position + [2.0, 0, 0], P1_POSE.rotation)
    with pytest.raises(ServoarmError, match=r"move 1: the target .* is out of reach \(beyond_reach\)"):
        Planner(nj130).plan([Lin(far)], start_at_p1(nj130))
    # Both ends reachable, but the line runs through the robot's own axis 1 and out of reach.
    behind = Pose(P1_POSE.position * [-1, 1, 1], P1_POSE.rotation)
    with pytest.raises(ServoarmError, match=r"move 1 at t = .*(out of reach|leave its range|would jump)"):
        Planner(nj130).plan([Lin(behind)], start_at_p1(nj130))


def test_circ_runs_on_its_circle_through_the_via_point(nj130):
    start = start_at_p1(nj130)
    a = nj130.fk(start).position
    via, end = a + [-0.2, 0.2, 0.05], a + [-0.4, 0.0, 0.1]
    plan = Planner(nj130, CartesianLimits(speed=0.3)).plan([Circ(via, Pose(end, P1_POSE.rotation))], start)
    p = plan.pose[:, :3, 3]
    seg = build_segment(Planner(nj130), 0, Circ(via, Pose(end, P1_POSE.rotation)), 0, start, 1.0)
    r = np.linalg.norm(p - seg.path.centre, axis=1)
    assert np.abs(r - seg.path.radius).max() < 1e-9
    assert np.abs((p - seg.path.centre) @ seg.path.normal).max() < 1e-9  # in its plane
    assert np.linalg.norm(p - via, axis=1).min() < 0.3 * 4e-3  # passes the via point
    assert np.abs(plan.pose[-1, :3, 3] - end).max() < 1e-12
    with pytest.raises(ServoarmError, match="lie on a line"):
        Planner(nj130).plan([Circ(a + [0.1, 0, 0], Pose(a + [0.2, 0, 0], P1_POSE.rotation))], start)


def test_sequences_with_dwell_share_one_time_grid(nj130):
    moves = [Ptp(joints=np.radians([10, 5, 20, 0, -30, 0])), Lin(P1_POSE, dwell=0.25), Lin(P2_POSE)]
    plan = Planner(nj130).plan(moves, np.zeros(6))
    assert np.allclose(np.diff(plan.t), 4e-3)
    assert list(np.unique(plan.move)) == [0, 1, 2]
    held = (plan.move == 1) & (plan.s_dot == 0) & (plan.t > plan.t[plan.move == 1][0] + 0.1)
    assert held.sum() >= 0.25 / 4e-3 - 2  # the dwell
    assert np.abs(plan.pose[-1] - P2_POSE.matrix).max() < 1e-12
    assert np.abs(np.diff(plan.q, axis=0)).max() < 0.05  # continuous joints


TASK = """\
format: servoarm-task/1
units: {length: mm, angle: deg}
angle_set: paper
start: {pose: [1397.5, 0, 1346.9, 0, 90, 0], config: [-1, -1, 1]}
limits: {path_speed: 500, path_acceleration: 2000, path_jerk: 20000, orientation_speed: 60}
moves:
  - {type: lin, to: [1397.5, 200, 1346.9, 0, 90, 0], dwell: 0.1}
  - {type: path, csv: path.csv}
  - {type: ptp, joints: [0, 0, 20, 0, -20, 0], speed_factor: 0.5}
"""


def test_task_file_with_a_csv_path(nj130, tmp_path):
    (tmp_path / "task.yaml").write_text(TASK)
    (tmp_path / "path.csv").write_text(
        "x_mm,y_mm,z_mm,a_deg,b_deg,c_deg\n1397.5,250,1346.9,0,90,0\n1350,300,1346.9,0,90,0\n1300,300,1400,0,90,0\n"
    )
    task = read_task(tmp_path / "task.yaml", nj130)
    assert task.limits.speed == pytest.approx(0.5) and task.limits.orientation_speed == pytest.approx(np.pi / 3)
    plan = Planner(nj130, task.limits).plan(task.moves, task.start)
    assert np.abs(plan.pose[plan.move == 1][-1, :3, 3] - [1.3, 0.3, 1.4]).max() < 1e-12
    assert np.abs(np.degrees(plan.q[-1]) - [0, 0, 20, 0, -20, 0]).max() < 1e-9


def test_time_stamped_path_is_followed_as_stamped(nj130, tmp_path):
    start = start_at_p1(nj130)
    here = nj130.fk(start)
    x, y, z = (float(v) for v in here.position)
    a, b, c = (repr(float(v)) for v in here.angles("paper"))
    stamps = np.linspace(0, 1, 251)  # every 4 ms, the sample time
    ys = y + 0.1 * (stamps - np.sin(2 * np.pi * stamps) / (2 * np.pi))  # starts and ends at rest
    rows = ["t_s,x_m,y_m,z_m,a_rad,b_rad,c_rad"] + [
        f"{float(t)!r},{x!r},{float(v)!r},{z!r},{a},{b},{c}" for t, v in zip(stamps, ys)
    ]
    (tmp_path / "p.csv").write_text("\n".join(rows) + "\n")
    from servoarm.motion.task import read_path_csv

    poses, times = read_path_csv(tmp_path / "p.csv", "paper")
    plan = Planner(nj130).plan([PathMove(poses, times)], start)
    assert plan.events == [] and plan.t[-1] == pytest.approx(1.0)
    for k in (50, 125, 250):  # samples at the stamps 0.2, 0.5 and 1.0 s
        assert plan.pose[k, 1, 3] == pytest.approx(ys[k], abs=1e-12)


def test_a_path_of_one_pose_gets_one_message_naming_the_move(nj130):
    start = start_at_p1(nj130)
    here = nj130.fk(start).matrix[None]
    with pytest.raises(ServoarmError, match=r"^move 1: the path's only pose is where the TCP already is"):
        Planner(nj130).plan([PathMove(here)], start)
    with pytest.raises(ServoarmError, match=r"^move 1: a path with times needs at least 2 poses, it has 1$"):
        Planner(nj130).plan([PathMove(here, np.array([0.0]))], start)


@pytest.mark.parametrize(
    "edit,needle",
    [
        (lambda t: t.replace("angle_set: paper\n", ""), "field 'angle_set' is required"),
        (
            lambda t: t.replace("type: lin, to:", "type: lin, via: [1, 2, 3], to:"),
            "'via' does not belong to a 'lin' move",
        ),
        (lambda t: t.replace("speed_factor: 0.5", "speed_factor: 2"), "moves[2].speed_factor"),
        (lambda t: t.replace("config: [-1, -1, 1]", "config: [-1, 0, 1]"), "start.config[1]"),
        (lambda t: t.replace("path.csv", "missing.csv"), "cannot read the CSV file"),
        (lambda t: "robot: kuka-kr6-r700-sixx\n" + t, "field 'robot' = 'kuka-kr6-r700-sixx', but the robot given is"),
        (lambda t: t.replace("to: [1397.5, 200", "to: [1e12, 200"), "beyond +-1e+09"),
    ],
)
def test_bad_task_files(nj130, tmp_path, edit, needle):
    (tmp_path / "task.yaml").write_text(edit(TASK))
    (tmp_path / "path.csv").write_text("x_mm,y_mm,z_mm,a_deg,b_deg,c_deg\n1397.5,250,1346.9,0,90,0\n")
    with pytest.raises(ServoarmError) as info:
        read_task(tmp_path / "task.yaml", nj130)
    assert needle in str(info.value)


@pytest.mark.parametrize(
    "csv,needle",
    [
        ("x,y,z,a,b,c\n1,2,3,0,0,0\n", "its first line names none of the columns t_s, x_m|x_mm"),
        ("x_m,y_m,z_m,a_rad,b_rad\n1,2,3,0,0\n", "columns for c are missing"),
        ("x_m,y_m,z_m,a_rad,b_rad,c_rad\n1,2,3,0,zero,0\n", "column 'b_rad' holds 'zero', not a number"),
        ("t_s,x_m,y_m,z_m,a_rad,b_rad,c_rad\n1,1,2,3,0,0,0\n0,1,2,3,0,0,0\n", "the times in t_s must increase"),
    ],
)
def test_bad_path_csv(tmp_path, csv, needle):
    from servoarm.motion.task import read_path_csv

    (tmp_path / "p.csv").write_text(csv)
    with pytest.raises(ServoarmError, match=needle):
        read_path_csv(tmp_path / "p.csv", "paper")


def test_plan_cli_writes_setpoints_and_plots(tmp_path, capsys):
    import pyarrow.parquet as pq

    (tmp_path / "task.yaml").write_text(TASK)
    (tmp_path / "path.csv").write_text("x_mm,y_mm,z_mm,a_deg,b_deg,c_deg\n1397.5,250,1346.9,0,90,0\n")
    out = tmp_path / "out"
    assert main(["plan", "comau-nj130", str(tmp_path / "task.yaml"), "--out", str(out)]) == 0
    table = pq.read_table(out / "setpoints.parquet")
    assert table.num_rows == json.loads((out / "plan.json").read_text())["samples"]
    assert {"t_s", "x_m", "q1_rad", "qd1_rad_s", "qdd1_rad_s2", "qddd1_rad_s3", "arm"} <= set(table.column_names)
    assert (out / "setpoints.csv").read_text().startswith('"t_s"')
    assert (out / "joint_kinematics.png").stat().st_size > 10_000
    assert not list(out.glob(".*.tmp"))


def test_blended_lins_round_the_corner_without_stopping(nj130):
    start = start_at_p1(nj130)
    here = nj130.fk(start)
    corner, end = here.position + [0, 0.3, 0], here.position + [-0.3, 0.3, 0]
    a, b = Pose(corner, here.rotation), Pose(end, here.rotation)
    planner = Planner(nj130, CartesianLimits(speed=0.3))
    stop = planner.plan([Lin(a), Lin(b)], start)
    blend = planner.plan([Lin(a, blend=0.05), Lin(b)], start)
    p = blend.pose[:, :3, 3]
    gap = np.linalg.norm(p - corner, axis=1)
    k = int(np.argmin(gap))
    # A 90-degree corner blended with radius r passes it at r / (2 sqrt 2) (the Bezier's midpoint),
    # at the speed whose centripetal acceleration v^2 kappa is half the limit (kappa = sqrt(2) / r).
    kappa = np.sqrt(2) / 0.05
    v_corner = min(0.3, np.sqrt(0.5 * 2.0 / kappa))
    assert gap[k] == pytest.approx(0.05 / (2 * np.sqrt(2)), abs=5e-4)
    assert blend.s_dot[k] == pytest.approx(v_corner, rel=1e-6)  # no stop at the corner
    assert np.min(stop.s_dot[(stop.t > 0.5) & (stop.t < stop.t[-1] - 0.5)]) < 1e-3  # where the unblended one stops
    # No jump in the TCP velocity: per sample it changes by at most the path acceleration plus the
    # centripetal acceleration (at most half the limit), i.e. 1.5 times the limit of 2 m/s^2.
    v = np.diff(p, axis=0) / 4e-3
    assert np.linalg.norm(np.diff(v, axis=0), axis=1).max() < 1.5 * 2.0 * 4e-3 * (1 + 1e-3)
    assert np.abs(blend.pose[-1] - b.matrix).max() < 1e-12
    with pytest.raises(ServoarmError, match="exceeds half of a line"):
        planner.plan([Lin(a, blend=0.2), Lin(b)], start)
    with pytest.raises(ServoarmError, match="the last move cannot blend"):
        planner.plan([Lin(a, blend=0.05)], start)
    with pytest.raises(ServoarmError, match="a blend needs a LIN to follow"):
        planner.plan([Lin(a, blend=0.05), Ptp(joints=start)], start)


def test_limits_left_out_are_si_defaults_whatever_the_units(nj130, tmp_path):
    text = TASK.replace(
        "limits: {path_speed: 500, path_acceleration: 2000, path_jerk: 20000, orientation_speed: 60}\n",
        "limits: {path_speed: 250}\n",
    )
    (tmp_path / "task.yaml").write_text(text)
    (tmp_path / "path.csv").write_text("x_mm,y_mm,z_mm,a_deg,b_deg,c_deg\n\n1397.5,250,1346.9,0,90,0\n\n")
    task = read_task(tmp_path / "task.yaml", nj130)
    assert task.limits == CartesianLimits(speed=0.25)  # 250 mm/s given, the rest SI defaults


def test_slowed_down_only_where_needed(nj130, monkeypatch):
    fast = CartesianLimits(speed=5.0, acceleration=50.0, jerk=500.0)
    local = Planner(nj130, fast).plan([Lin(P2_POSE)], start_at_p1(nj130))
    assert any("where needed" in e for e in local.events)
    assert_within_joint_limits(nj130, local, Planner(nj130, fast), slack=1.0 + 1e-6)
    assert np.abs(local.pose[-1] - P2_POSE.matrix).max() < 1e-12 and np.allclose(np.diff(local.t), 4e-3)
    # The same move slowed down as a whole takes longer.
    monkeypatch.setattr(planner_module, "slow_where_needed", lambda *args: None)
    whole = Planner(nj130, fast).plan([Lin(P2_POSE)], start_at_p1(nj130))
    assert any("slowed down" in e and "where needed" not in e for e in whole.events)
    assert local.t[-1] < 0.9 * whole.t[-1]
    p = local.pose[:, :3, 3]  # and still on the straight line
    d = (P2_POSE.position - P1_POSE.position) / np.linalg.norm(P2_POSE.position - P1_POSE.position)
    assert np.linalg.norm(np.cross(p - P1_POSE.position, d), axis=1).max() < 1e-9
