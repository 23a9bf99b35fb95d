"""Fault hunting: random damage to robot and task files may only give the documented error
(ServoarmError with a message), never another exception, a crash or a NaN."""

import copy

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from servoarm.io.errors import ServoarmError
from servoarm.model.robot import Robot, bundled_robot_files
from servoarm.model.robotfile import parse_robot_spec

NJ130 = yaml.safe_load(open(bundled_robot_files()["comau-nj130"]).read())

junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=8),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.lists(st.floats(-1e3, 1e3), max_size=8),
    st.just({}),
    st.just([[1, 2], [3]]),
    st.sampled_from([-1, 0, 1e-300, 1e300, "deg(1)", "rad(x)"]),
)


def paths(node, prefix=()):
    """Every path to a value in a YAML tree."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from paths(v, prefix + (i,))


ALL_PATHS = [p for p in paths(NJ130) if p]


def damaged(tree, path, value, delete):
    tree = copy.deepcopy(tree)
    node = tree
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return tree


def check_robot(robot):
    """A robot that loads must give finite answers."""
    q = np.zeros(6)
    assert np.all(np.isfinite(robot.fk(q).matrix))
    result = robot.ik(robot.fk(q))
    for s in result.solutions:
        assert np.all(np.isfinite(s.joints))
    if robot.dynamics is not None:
        assert np.all(np.isfinite(robot.dynamics.holding_torque(q)))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(ALL_PATHS), junk, st.booleans())
def test_damaged_robot_files_give_only_clear_errors(path, value, delete):
    text = yaml.safe_dump(damaged(NJ130, path, value, delete))
    try:
        robot = Robot(parse_robot_spec(text, "fuzz.yaml"), "fuzz.yaml")
    except ServoarmError as exc:
        assert str(exc).startswith("fuzz.yaml") or "robot" in str(exc) or str(exc)
        return
    check_robot(robot)


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=200))
def test_random_bytes_as_a_robot_file(data):
    with pytest.raises(ServoarmError):
        Robot(parse_robot_spec(data.decode("utf-8", "replace"), "bytes.yaml"))


TASK = {
    "format": "servoarm-task/1",
    "units": {"length": "m", "angle": "rad"},
    "angle_set": "paper",
    "start": {"pose": [1.3975, 0, 1.3469, 0, 1.5708, 0], "config": [-1, -1, 1]},
    "limits": {"path_speed": 0.5, "path_acceleration": 2.0, "path_jerk": 20.0, "orientation_speed": 1.0},
    "moves": [
        {"type": "lin", "to": [1.3975, 0.2, 1.3469, 0, 1.5708, 0], "blend": 0.05},
        {"type": "lin", "to": [1.2, 0.2, 1.3469, 0, 1.5708, 0]},
        {"type": "ptp", "joints": [0, 0, 0.3, 0, -0.3, 0]},
        {"type": "circ", "via": [1.3, 0.1, 1.4], "to": [1.2, 0.0, 1.45, 0, 1.5708, 0]},
    ],
}
TASK_PATHS = [p for p in paths(TASK) if p]


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(st.sampled_from(TASK_PATHS), junk, st.booleans())
def test_damaged_task_files_give_only_clear_errors(tmp_path, path, value, delete):
    from servoarm.motion.planner import Planner
    from servoarm.motion.task import read_task

    robot = Robot.load("comau-nj130")
    file = tmp_path / "task.yaml"
    file.write_text(yaml.safe_dump(damaged(TASK, path, value, delete)))
    try:
        task = read_task(file, robot)
        plan = Planner(robot, task.limits, task.spec.profile, task.spec.on_joint_limit).plan(task.moves, task.start)
    except ServoarmError:
        return
    for name in ("q", "qd", "qdd", "qddd", "pose"):
        assert np.all(np.isfinite(getattr(plan, name)))


def test_the_undamaged_task_plans():
    from servoarm.motion.planner import Planner
    from servoarm.motion.task import Task, TaskSpec

    robot = Robot.load("comau-nj130")
    task = Task(TaskSpec.model_validate(TASK), robot)
    plan = Planner(robot, task.limits).plan(task.moves, task.start)
    assert len(plan.t) > 100


JOB = {
    "format": "servoarm-job/1",
    "name": "fuzz",
    "robot": "comau-nj130",
    "payload": {"mass": 10.0, "com": [0, 0, 0.1], "inertia": {"ixx": 0.1, "iyy": 0.1, "izz": 0.05}},
    "task": {
        "angle_set": "paper",
        "start": {"joints": [0, 0, 0.35, 0, -0.35, 0]},
        "limits": {"path_speed": 0.5},
        "moves": [{"type": "lin", "to": [1.3975, 0.05, 1.3469, 0, 1.5708, 0]}],
    },
    "controller": {"preset": "consistent", "damping": 0.707, "axes": [{"K_v": 40.0}, None, None, None, None, None]},
    "simulation": {"velocity_feedforward": 1.0, "torque_feedforward": 1.0, "settle_time": 0.05, "log_every": 4},
    "analysis": {"settle_band": 5e-5},
    "output": {"formats": ["parquet"], "plots": False, "report": False},
}
JOB_PATHS = [p for p in paths(JOB) if p]


@settings(
    max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(st.sampled_from(JOB_PATHS), junk, st.booleans())
def test_damaged_jobs_give_only_clear_errors_or_finite_results(tmp_path, path, value, delete):
    from servoarm.twin.job import read_job, run_job

    file = tmp_path / "job.yaml"
    file.write_text(yaml.safe_dump(damaged(JOB, path, value, delete)))
    try:
        job = read_job(file)
        if job.options.settle_time > 2 or job.options.log_every > 1000:
            return  # a valid but long run: not what this test is for
        result = run_job(job)
    except ServoarmError as exc:
        assert str(exc)
        return
    tr = result.tracks
    assert np.all(np.isfinite(tr.actual)) and np.all(np.isfinite(tr.target))
    assert all(np.isfinite(v) for v in result.summary.tcp.max_deviation_mm)


def test_the_undamaged_job_runs(tmp_path):
    from servoarm.twin.job import read_job, run_job

    (tmp_path / "job.yaml").write_text(yaml.safe_dump(JOB))
    result = run_job(read_job(tmp_path / "job.yaml"))
    assert result.error is None and result.summary.tcp.max_distance_mm < 0.05


matrix_entry = st.one_of(st.floats(-10, 10), st.sampled_from([np.nan, np.inf, -np.inf, 1e300, 0.0]))


@settings(max_examples=300, deadline=None)
@given(st.lists(matrix_entry, min_size=16, max_size=16), st.booleans())
def test_malformed_poses_give_only_clear_errors(entries, homogeneous):
    robot = Robot.load("comau-nj130")
    pose = np.array(entries).reshape(4, 4)
    if homogeneous:
        pose[3] = [0, 0, 0, 1]
    try:
        result = robot.ik(pose)
    except ServoarmError as exc:
        assert str(exc)
        return
    for s in result.solutions:
        assert np.all(np.isfinite(s.joints))


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 1e-3),
    st.lists(st.floats(-4, 4), min_size=3, max_size=3),
)
def test_any_rigid_pose_gives_finite_solutions_or_a_reach_status(quaternion, position):
    from servoarm.kinematics.poses import Pose

    robot = Robot.load("comau-nj130")
    result = robot.ik(Pose.from_quaternion(position, quaternion), include_unusable=True)
    assert result.reach in ("reachable", "beyond_reach", "inside_reach", "inside_shoulder_offset")
    for s in result.solutions:
        assert np.all(np.isfinite(s.joints))
        if s.usable:
            assert np.allclose(robot.fk(s.joints).matrix, Pose.from_quaternion(position, quaternion).matrix, atol=1e-9)


# -- Hostile files (issue 19): every file kind, through its own reader ----------------------------
# A hostile file may only give a ServoarmError whose message quotes no content of a foreign file,
# and never a hang, a recursion error or unbounded memory. New file kinds join FILE_KINDS.

import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

from servoarm.io.yamlfiles import MAX_BYTES  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SECRET = "s3cr3t-c0ntent"  # in foreign files: no message may show it


def _read_robot(path):
    Robot.from_file(path)


def _read_task(path):
    from servoarm.motion.task import read_task

    read_task(path, Robot.load("comau-nj130"))


def _read_job(path):
    from servoarm.twin.job import read_job

    read_job(path)


def _read_sweep(path):
    from servoarm.studies.sweep import read_sweep

    read_sweep(path)


def _read_column_map(path):
    from servoarm.io.columnmap import read_column_map

    read_column_map(path)


def _read_controller(path):
    from servoarm.twin.replay import read_controllers

    read_controllers(path, Robot.load("kuka-kr300-r2500-ultra"))


# kind: (reader, a valid file of that kind to damage)
FILE_KINDS = {
    "robot": (_read_robot, bundled_robot_files()["comau-nj130"].read_text()),
    "task": (_read_task, yaml.safe_dump(TASK)),
    "job": (_read_job, yaml.safe_dump(JOB)),
    "sweep": (_read_sweep, (ROOT / "examples" / "sweep-kv-speed.yaml").read_text()),
    "column map": (_read_column_map, (ROOT / "examples" / "columns" / "kuka-kr300.yaml").read_text()),
    "controller": (_read_controller, (ROOT / "examples" / "controllers" / "kuka-kr300-published.yaml").read_text()),
}


def _bomb(levels, width):
    lines = [f"b0: &b0 [{SECRET!r}]"]
    lines += [f"b{i}: &b{i} [" + ", ".join([f"*b{i - 1}"] * width) + "]" for i in range(1, levels + 1)]
    return "\n".join(lines) + "\n"


hostile_part = st.one_of(
    st.builds(_bomb, st.integers(1, 12), st.integers(1, 12)),  # alias bombs
    st.builds(lambda n, c: c * n, st.integers(1, 200_000), st.sampled_from(["[", "{a: ", "- "])),  # depth
    st.builds(lambda n: "x: &x [*x]\n" * n, st.integers(1, 3)),  # a value holding itself
    st.sampled_from(
        [
            "<<: *nothing\n",
            "<<: [1, 2]\n",
            "<<: 3\n",
            "m: &m {a: 1}\nn: {<<: *m, a: 2}\n",
            "k: {<<: {x: 1}, <<: {y: 2}}\n",
            "a: 1\na: 2\n",
            "? [1, 2]\n: 3\n",
            "!!python/object:os.system x\n",
            'name: "x\\u001b[31m\\nservoarm: error: fake"\n',
            "\ufeff\ufeff",
            "\x00",
            "%YAML 1.1\n---\n---\n",
        ]
    ),
    st.builds(lambda n: f"{SECRET}:x:0:0::/root:/bin/sh\n" * n, st.integers(1, 30)),  # a foreign file
    st.text(max_size=40),
)


@settings(
    max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(
    st.sampled_from(sorted(FILE_KINDS)),
    st.lists(hostile_part, min_size=1, max_size=3),
    st.sampled_from(["alone", "before", "after", "inside"]),
)
def test_hostile_files_of_every_kind_give_only_clear_errors(tmp_path, kind, parts, where):
    reader, valid = FILE_KINDS[kind]
    hostile = "".join(parts)
    if where == "alone":
        text = hostile
    elif where == "before":
        text = hostile + "\n" + valid
    elif where == "after":
        text = valid + "\n" + hostile
    else:  # in a value of the valid file
        text = valid.replace("\n", "\nhostile: " + hostile.replace("\n", " ") + "\n", 1)
    file = tmp_path / f"{kind.replace(' ', '-')}.yaml"
    file.write_text(text, encoding="utf-8", errors="replace")
    tracemalloc.start()
    try:
        reader(file)
    except ServoarmError as exc:
        message = str(exc)
        assert message and (where != "alone" or SECRET not in message), message
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < 300e6


def test_a_file_above_the_size_bound_is_refused_unread(tmp_path):
    for kind, (reader, valid) in FILE_KINDS.items():
        file = tmp_path / "big.yaml"
        file.write_text(valid + "#" * (MAX_BYTES + 1))
        with pytest.raises(ServoarmError, match="too large for a"):
            reader(file)


def _path_csv(path):
    from servoarm.motion.task import read_path_csv

    read_path_csv(path, "paper")


def _joints_csv(path):
    from servoarm.motion.task import read_joints_csv

    read_joints_csv(path, Robot.load("comau-nj130"))


def _measured_csv(path):
    from servoarm.twin.compare import read_measurement

    read_measurement(path, "paper", lambda: Robot.load("comau-nj130"))


def _recording(path):
    from servoarm.io.columnmap import load_recording

    load_recording(path, ROOT / "examples" / "columns" / "kuka-kr300.yaml")


def _wrench_csv(path):  # a process wrench over a move of 0.1 s
    from servoarm.motion.process import _csv_wrench

    _csv_wrench(path, np.array([0.0, 0.1]), np.array([0.0, 0.01]), "fuzz")


def _tracker_recording(path):  # the calibration's measurements
    from servoarm.io.columnmap import load_recording

    load_recording(path, ROOT / "examples" / "columns" / "ur10-laser-tracker.yaml")


CSV_KINDS = {
    "path": (_path_csv, "x_mm,y_mm,z_mm,a_deg,b_deg,c_deg\n1397.5,0,1346.9,0,90,0\n1397.5,5,1346.9,0,90,0\n"),
    "joints": (
        _joints_csv,
        "t_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad\n0,0,0,0.3,0,-0.3,0\n0.004,0,0,0.3001,0,-0.3001,0\n",
    ),
    "measured": (_measured_csv, "t_s,x_mm,y_mm,z_mm\n0,1397.5,0,1346.9\n0.004,1397.5,0.1,1346.9\n"),
    "recording": (
        _recording,
        (ROOT / "data" / "kuka-kr300" / "trajectory-A.csv").read_text()[:20000].rsplit("\n", 1)[0] + "\n",
    ),
    "wrench": (_wrench_csv, "t_s,fx_N,fy_N,fz_N,mx_Nm,my_Nm,mz_Nm\n0,10,-5,30,0,0.5,0\n0.2,12,-4,31,0,0.4,0\n"),
    "tracker": (
        _tracker_recording,
        "\n".join((ROOT / "data" / "ur10-laser-tracker" / "series_A_grid.csv").read_text().splitlines()[:30]) + "\n",
    ),
}

hostile_cell = st.one_of(
    st.sampled_from(
        [
            "nan",
            "-inf",
            "1e309",
            "",
            " ",
            "\x00",
            "\x1b[31m",
            '"1,2"',
            "0x10",
            "1_000",
            "１",
            "1e-400",
            SECRET,
            "\ufeff1",
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=6),
)


@settings(
    max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(
    st.sampled_from(sorted(CSV_KINDS)),
    st.integers(0, 3),
    st.integers(0, 40),
    hostile_cell,
    st.sampled_from(["cell", "line", "header", "foreign", "bytes"]),
    st.binary(max_size=40),
)
def test_hostile_csv_files_of_every_kind_give_only_clear_errors(tmp_path, kind, row, col, cell, how, junk):
    reader, valid = CSV_KINDS[kind]
    lines = valid.splitlines()
    r = min(row, len(lines) - 1)
    cells = lines[r].split(",")
    if how == "cell":
        cells[col % len(cells)] = cell
        lines[r] = ",".join(cells)
    elif how == "line":
        lines.insert(r, cell)
    elif how == "header":
        lines[0] = lines[0].replace(lines[0].split(",")[col % len(cells)], cell, 1)
    elif how == "foreign":
        lines = [f"{SECRET}:x:{i}:{i}::/home:/bin/sh" for i in range(5)]
    file = tmp_path / "data.csv"
    data = ("\n".join(lines) + "\n").encode("utf-8", "surrogatepass")
    file.write_bytes(data + junk if how == "bytes" else data)
    try:
        reader(file)
    except ServoarmError as exc:
        assert str(exc) and (how != "foreign" or SECRET not in str(exc)), str(exc)
