"""Robot files: the bundled robots, the OPW conversion, and errors for malformed files."""

import textwrap

import numpy as np
import pytest

from conftest import BUNDLED
from servoarm.io.errors import ServoarmError
from servoarm.model.robot import Robot
from servoarm.model.robotfile import parse_robot_spec


def opw_forward(p: dict, sign, offset, q_controller) -> np.ndarray:
    """ROS-Industrial opw_kinematics forward(), written out independently as the oracle:
    q = q_controller * sign - offset, wrist centre from psi3 and k, R = r_0c * r_ce."""
    q = np.asarray(q_controller) * sign - offset
    psi3, k = np.arctan2(p["a2"], p["c3"]), np.hypot(p["a2"], p["c3"])
    cx1 = p["c2"] * np.sin(q[1]) + k * np.sin(q[1] + q[2] + psi3) + p["a1"]
    cy1 = p["b"]
    cz1 = p["c2"] * np.cos(q[1]) + k * np.cos(q[1] + q[2] + psi3)
    c = np.array([cx1 * np.cos(q[0]) - cy1 * np.sin(q[0]), cx1 * np.sin(q[0]) + cy1 * np.cos(q[0]), cz1 + p["c1"]])
    s1, s2, s3, s4, s5, s6 = np.sin(q)
    c1, c2, c3, c4, c5, c6 = np.cos(q)
    r_0c = np.array(
        [
            [c1 * c2 * c3 - c1 * s2 * s3, -s1, c1 * c2 * s3 + c1 * s2 * c3],
            [s1 * c2 * c3 - s1 * s2 * s3, c1, s1 * c2 * s3 + s1 * s2 * c3],
            [-s2 * c3 - c2 * s3, 0, -s2 * s3 + c2 * c3],
        ]
    )
    r_ce = np.array(
        [
            [c4 * c5 * c6 - s4 * s6, -c4 * c5 * s6 - s4 * c6, c4 * s5],
            [s4 * c5 * c6 + c4 * s6, -s4 * c5 * s6 + c4 * c6, s4 * s5],
            [-s5 * c6, s5 * s6, c5],
        ]
    )
    t = np.eye(4)
    t[:3, :3] = r_0c @ r_ce
    t[:3, 3] = c + p["c4"] * t[:3, 2]
    return t


@pytest.mark.parametrize(
    "name", [n for n in BUNDLED if not n.startswith(("comau-nj130", "kuka-kr300", "ur10"))]
)  # the OPW robots
def test_opw_robots_convert_exactly(robots, name):
    robot = robots[name]
    opw = robot.spec.kinematics.opw
    geometry = opw.opw_kinematics_geometric_parameters.model_dump()
    sign = np.array(opw.opw_kinematics_joint_sign_corrections)
    offset = np.array([np.radians(o.value) for o in opw.opw_kinematics_joint_offsets])  # files are in degrees
    rng = np.random.default_rng(0)
    for q_controller in rng.uniform(-np.pi, np.pi, (200, 6)):
        expected = opw_forward(geometry, sign, offset, q_controller)
        got = robot.fk(robot.dh_from_controller(q_controller)).matrix
        assert np.abs(got - expected).max() < 1e-14


def test_nj130_dh_model_matches_its_opw_model(nj130):
    # comau-nj130-data.md 2.2: OPW set of the NJ 130-2.0 (c3 = sqrt(0.58), printed there as 0.76158).
    geometry = {"a1": 0.4, "a2": -0.21, "b": 0, "c1": 0.55, "c2": 0.86, "c3": np.sqrt(0.58), "c4": 0.21}
    sign = np.array([-1, 1, -1, -1, 1, -1])
    rng = np.random.default_rng(1)
    for q_controller in rng.uniform(-np.pi, np.pi, (200, 6)):
        expected = opw_forward(geometry, sign, np.zeros(6), q_controller)
        got = nj130.fk(nj130.dh_from_controller(q_controller)).matrix
        assert np.abs(got - expected).max() < 1e-6  # Table 3 prints d4 = 0.7615773 (7 digits)


def test_nj130_ranges_map_back_to_the_controller_ranges(nj130):
    # comau-nj130-data.md 1.1, controller degrees.
    expected = [(-180, 180), (-60, 125), (-165, -15.42), (-200, 200), (-120, 120), (-720, 720)]
    ends = np.degrees(nj130.controller_from_dh(np.stack([nj130.lower, nj130.upper])))
    for j, (lo, hi) in enumerate(expected):
        assert sorted(ends[:, j]) == pytest.approx([lo, hi], abs=1e-9)


def test_opw_offsets_in_rosparam_form(robots):
    fanuc = robots["fanuc-r2000ic-165f"]  # offsets [0, 0, deg(-90.0), 0, 0, deg(180.0)], signs [1, 1, -1, -1, -1, -1]
    assert np.degrees(fanuc.controller_offset) == pytest.approx([0, 0, 90, 0, 0, -180])
    assert fanuc.controller_sign.tolist() == [1, 1, -1, -1, -1, -1]


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_robots_are_complete(robots, name):
    robot = robots[name]
    assert robot.analytic
    assert np.all(robot.lower < robot.upper) and np.all(robot.velocity > 0) and np.all(robot.acceleration > 0)
    for key in ("kinematics", "joints.position", "joints.velocity", "joints.acceleration"):
        assert robot.sources.get(key), f"{name}: no source for {key}"
    assert all(f"{np.degrees(v):.2f}" in str(robot) for v in robot.upper)  # the printed table shows the limits


GOOD = textwrap.dedent("""\
    format: servoarm-robot/1
    name: good
    units: {length: mm, angle: deg}
    kinematics:
      dh:
        - {a: 400, d: 550, alpha: -90}
        - {a: 860, d: 0, alpha: 0, theta_offset: -90}
        - {a: 210, d: 0, alpha: -90}
        - {a: 0, d: 761.5773, alpha: 90}
        - {a: 0, d: 0, alpha: -90}
        - {a: 0, d: 210, alpha: 0}
    tool: {position: [0, 0, 100], rotation: {angle_set: paper, angles: [0, 0, 180]}}
    joints:
      - {name: J1, position_dh: [-180, 180], velocity: 100, acceleration: 500}
      - {name: J2, position_dh: [-60, 125], velocity: 100, acceleration: 500}
      - {name: J3, position_dh: [-75, 75], velocity: 100, acceleration: 500}
      - {name: J4, position_dh: [-200, 200], velocity: 100, acceleration: 500}
      - {name: J5, position_dh: [-120, 120], velocity: 100, acceleration: 500}
      - {name: J6, position_dh: [-360, 360], velocity: 100, acceleration: 500}
    """)


def test_units_of_the_file_apply_to_every_value(nj130):
    robot = Robot(parse_robot_spec(GOOD, "good.yaml"))
    assert robot.dh[3, 1] == pytest.approx(0.7615773) and robot.dh[0, 2] == pytest.approx(-np.pi / 2)
    assert robot.velocity[0] == pytest.approx(np.radians(100)) and robot.jerk is None
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    flange = nj130.fk(q).matrix
    assert np.allclose(robot.fk(q).position, flange[:3, 3] + 0.1 * flange[:3, 2], atol=1e-12)


@pytest.mark.parametrize(
    "edit,needles",
    [
        (lambda t: t.replace("  - {a: 0, d: 210, alpha: 0}\n", ""), ["good.yaml:5", "kinematics.dh", "at least 6"]),
        (
            lambda t: t.replace("alpha: -90}\n    - {a: 860", "alpha: lots}\n    - {a: 860"),
            ["good.yaml:6", "kinematics.dh[0].alpha", "'lots'"],
        ),
        (
            lambda t: t.replace(
                "velocity: 100, acceleration: 500}\n  - {name: J2", "velocity: -3, acceleration: 500}\n  - {name: J2"
            ),
            ["good.yaml:14", "joints[0].velocity", "-3", "greater than 0"],
        ),
        (lambda t: t.replace("[-60, 125]", "[125, -60]"), ["joints[1]", "lower must be below upper"]),
        (lambda t: t.replace("length: mm", "length: inch"), ["units.length", "'inch'", "'m' or 'mm'"]),
        (lambda t: t.replace("name: good", "nmae: good"), ["field 'name' is required", "field 'nmae' is not allowed"]),
        (lambda t: t.replace("angle_set: paper", "angle_set: xyz"), ["tool.rotation.angle_set", "'xyz'"]),
        (lambda t: t.replace("format: servoarm-robot/1", "format: robot/7"), ["not a robot file", "servoarm-robot/1"]),
        (lambda t: t.replace("d: 550", "d: .nan"), ["kinematics.dh[0].d", "finite"]),
        (
            lambda t: t.replace("position_dh: [-180, 180]", "position_controller: [-1, 1], position_dh: [-180, 180]"),
            ["joints[0]", "exactly one of 'position_dh' or 'position_controller'"],
        ),
        (
            lambda t: t + "controller_joints: {sign: [1, 1, 2, 1, 1, 1], offset: [0, 0, 0, 0, 0, 0]}\n",
            ["controller_joints.sign[2]", "= 2"],
        ),
        (lambda t: t.replace("kinematics:\n  dh:", "kinematics:\n  opw: {}\n  dh:"), ["kinematics.opw"]),
        (lambda t: "format: [unclosed\n", ["good.yaml:2", "not valid YAML"]),
        (lambda t: t.replace("d: 550", "d: yes"), ["kinematics.dh[0].d", "'yes'"]),
        (lambda t: t.replace("name: good", "name: good\nname: twice"), ["good.yaml:3", "duplicate key 'name'"]),
        (
            lambda t: t.replace(
                "velocity: 100, acceleration: 500}\n  - {name: J2",
                "velocity: 100, acceleration: 500, jerk: 5}\n  - {name: J2",
            ),
            ["'jerk' is given for joints ['J1'] only"],
        ),
        (
            lambda t: t.replace(
                "rotation: {angle_set: paper, angles: [0, 0, 180]}", "rotation: {quaternion_wxyz: [0, 0, 0, 0]}"
            ),
            ["tool.rotation", "zero length"],
        ),
        (lambda t: "- just\n- a list\n", ["good.yaml", "not a robot file"]),
    ],
)
def test_malformed_files_name_the_field(edit, needles):
    with pytest.raises(ServoarmError) as info:
        Robot(parse_robot_spec(edit(GOOD), "good.yaml"))
    message = str(info.value)
    for needle in needles:
        assert needle in message, message


def test_bad_opw_offset_expression():
    text = textwrap.dedent("""\
        format: servoarm-robot/1
        name: x
        kinematics:
          opw:
            opw_kinematics_geometric_parameters: {a1: 0.1, a2: 0, b: 0, c1: 0.5, c2: 0.6, c3: 0.6, c4: 0.1}
            opw_kinematics_joint_offsets: [0, 0, deg(-90.0), 0, 0, __import__('os')]
        joints: []
        """)
    with pytest.raises(ServoarmError) as info:
        parse_robot_spec(text, "x.yaml")
    assert "opw_kinematics_joint_offsets" in str(info.value) and "is not a number, deg(x) or rad(x)" in str(info.value)


def test_controller_map_is_refused_with_opw():
    import yaml

    data = yaml.safe_load(GOOD)
    data["kinematics"] = {
        "opw": {
            "opw_kinematics_geometric_parameters": {
                "a1": 100,
                "a2": 0,
                "b": 0,
                "c1": 500,
                "c2": 600,
                "c3": 600,
                "c4": 100,
            }
        }
    }
    data["controller_joints"] = {"sign": [1] * 6, "offset": [0] * 6}
    text = yaml.safe_dump(data)
    with pytest.raises(ServoarmError, match="'controller_joints' must be left out with 'opw' kinematics"):
        parse_robot_spec(text, "x.yaml")


def test_unknown_robot_and_missing_file(tmp_path):
    with pytest.raises(ServoarmError, match="neither a bundled robot"):
        Robot.load("comau-nj999")
    with pytest.raises(ServoarmError, match="cannot read robot file"):
        Robot.load(str(tmp_path / "missing.yaml"))
