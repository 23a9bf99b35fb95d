"""Modes and deflections of the elastic robot (servoarm.model.elasticity), against closed-form
results of single elastic joints and the statics they must obey, and the two commands."""

import json

import numpy as np
import pytest

from servoarm.io.errors import ServoarmError
from servoarm.model.elasticity import deflection, lowest_frequency_map, modes, without_elasticity
from servoarm.model.robot import Robot

from conftest import servoarm_cli

HOME = np.radians([0, -90, 90, 0, 0, 0])
POSE = np.radians([20, -80, 100, 30, 40, -10])  # away from every singularity


@pytest.fixture(scope="module")
def kr300():
    return Robot.load("kuka-kr300-r2500-ultra")


def kr300_with(elastic_axes):
    """The KR300 with only the given joints (0-based) elastic, the others rigid."""
    return without_elasticity(Robot.load("kuka-kr300-r2500-ultra"), keep=elastic_axes)


def test_one_elastic_joint_with_locked_motors_is_a_torsion_pendulum():
    robot = kr300_with({0})
    m = modes(robot, POSE)
    c = robot.dynamics.elasticity.stiffness[0]
    m11 = robot.dynamics.mass_matrix(POSE)[0, 0]
    assert m.frequencies_hz == pytest.approx([np.sqrt(c / m11) / (2 * np.pi)], rel=1e-12)
    assert m.rigid_joints == (1, 2, 3, 4, 5) and m.mode_shapes.tolist() == [[1, 0, 0, 0, 0, 0]]


def test_one_elastic_joint_with_free_motors_is_a_two_mass_oscillator():
    robot = kr300_with({1})
    dyn = robot.dynamics
    m = modes(robot, POSE, "free")
    # The rest of the robot moves freely (rigid joints carry their rotors): the link side's
    # effective inertia is 1 / (M^-1)_22; the motor side's is the rotor, G^2 J_m.
    rotor = dyn.drive.gear_ratio**2 * dyn.drive.rotor_inertia
    mass = dyn.mass_matrix(POSE) + np.diag(np.where(np.arange(6) == 1, 0.0, rotor))
    link = 1 / np.linalg.inv(mass)[1, 1]
    c = dyn.elasticity.stiffness[1]
    assert m.rigid_body_modes == 6
    assert m.frequencies_hz == pytest.approx([np.sqrt(c * (1 / link + 1 / rotor[1])) / (2 * np.pi)], rel=1e-9)
    shape = m.mode_shapes[0]
    assert shape[7] == pytest.approx(-link / rotor[1] * shape[1], rel=1e-9)  # momentum balance of the pair


def test_kr300_modes_solve_the_eigenproblem_and_are_ordered(kr300):
    for motors in ("locked", "free"):
        m = modes(kr300, POSE, motors)
        assert len(m.frequencies_hz) == 6 and np.all(np.diff(m.frequencies_hz) > 0)
        assert np.all(np.abs(m.mode_shapes).max(axis=1) == 1)
    m = modes(kr300, POSE)
    mass, k = kr300.dynamics.mass_matrix(POSE), np.diag(kr300.dynamics.elasticity.stiffness)
    for f, shape in zip(m.frequencies_hz, m.mode_shapes):
        residual = k @ shape - (2 * np.pi * f) ** 2 * mass @ shape
        assert np.abs(residual).max() < 1e-8 * np.abs(k @ shape).max()
    # The soft wrist (1e4 Nm/rad) has the lowest mode, axis 5 against M55: about 3.5 Hz.
    assert m.frequencies_hz[0] == pytest.approx(3.5, abs=0.15) and np.argmax(np.abs(m.mode_shapes[0])) == 4
    # Free motors add the rotors' own freedom: every frequency lies above its locked one.
    assert np.all(modes(kr300, POSE, "free").frequencies_hz > m.frequencies_hz)


def test_lowest_frequency_map(kr300):
    first, second, f = lowest_frequency_map(kr300, POSE, (1, 2), grid=4)
    assert f.shape == (4, 4) and first[0] == kr300.lower[1] and second[-1] == kr300.upper[2]
    q = POSE.copy()
    q[1], q[2] = first[2], second[1]
    assert f[2, 1] == modes(kr300, q).frequencies_hz[0]


def test_point_mass_payload_leaves_no_frequency(kr300):
    from servoarm.model.dynamics import BodyInertia

    payload = kr300.dynamics.payload
    with pytest.raises(ServoarmError, match="mass matrix .* is singular"):
        modes(kr300.with_payload(BodyInertia.point_mass(payload.mass, payload.com)), POSE)


def test_deflection_under_a_vertical_force_at_home(kr300):
    # At home the TCP is 1.24 m in front of axis 2 (at x = 0.35 m) and 0.24 m in front of axis 5,
    # both horizontal: 1000 N down turns them by 1240 Nm / c2 and 240 Nm / c5.
    d = deflection(kr300, HOME, [0, 0, -1000, 0, 0, 0])
    c = kr300.dynamics.elasticity.stiffness
    assert d.joint_deflection[1] == pytest.approx(1240 / c[1], rel=1e-9)
    assert d.joint_deflection[4] == pytest.approx(240 / c[4], rel=1e-9)
    assert d.tcp_deflection[2] < 0  # the TCP goes down
    # Home is a wrist singularity (axes 4 and 6 in line): no Cartesian stiffness, and it says so.
    assert d.cartesian_stiffness is None and "singular" in d.stiffness_note
    # Gravity alone bends the soft wrist axis 5 by about 0.05 rad (data/kuka-kr300/README.md).
    assert d.gravity_joint_deflection[4] == pytest.approx(0.054, abs=0.003)


def test_deflection_statics(kr300):
    rng = np.random.default_rng(3)
    w = rng.normal(0, 500, 6)
    d = deflection(kr300, POSE, w)
    c = kr300.dynamics.elasticity.stiffness
    # Stiffness times deflection is the wrench, and the work of the wrench is the spring energy.
    assert d.cartesian_stiffness @ d.tcp_deflection == pytest.approx(w, rel=1e-7, abs=1e-6)
    assert w @ d.tcp_deflection == pytest.approx(np.sum(c * d.joint_deflection**2), rel=1e-9)
    assert np.allclose(d.cartesian_stiffness, d.cartesian_stiffness.T)
    # The TCP deflection is the motion of the TCP when the joints turn by the deflection.
    small = deflection(kr300, POSE, w * 1e-3)
    moved = kr300.fk(POSE + small.joint_deflection).position - kr300.fk(POSE).position
    assert moved == pytest.approx(small.tcp_deflection[:3], rel=1e-4, abs=1e-12)
    # A wrench in the tool frame is the same wrench turned into the world frame.
    r = kr300.fk(POSE).rotation
    tool = deflection(kr300, POSE, np.concatenate([r.T @ w[:3], r.T @ w[3:]]), frame="tool")
    assert tool.joint_deflection == pytest.approx(d.joint_deflection, rel=1e-9, abs=1e-15)
    # Gravity: the springs carry the holding torque.
    assert c * d.gravity_joint_deflection == pytest.approx(-kr300.dynamics.holding_torque(POSE), rel=1e-12)


def test_deflection_with_a_rigid_joint_has_no_cartesian_stiffness():
    robot = kr300_with({1, 2})
    d = deflection(robot, POSE, [0, 0, -1000, 0, 0, 0])
    assert d.cartesian_stiffness is None and "joints 1, 4, 5, 6 are rigid" in d.stiffness_note
    assert d.joint_deflection[0] == 0 and d.joint_deflection[1] != 0


def test_commands(kr300, tmp_path):
    out = json.loads(
        servoarm_cli("modes", "kuka-kr300-r2500-ultra", "20", "-80", "100", "30", "40", "-10", "--deg", "--json").stdout
    )
    assert out["frequencies_hz"] == pytest.approx(modes(kr300, POSE).frequencies_hz.tolist(), rel=1e-12)
    assert len(out["mode_shapes"]) == 6 and len(out["mode_shapes"][0]) == 6
    out = json.loads(
        servoarm_cli("modes", "kuka-kr300-r2500-ultra", *map(str, POSE), "--motors", "free", "--json").stdout
    )
    assert len(out["mode_shapes"][0]) == 12 and out["rigid_body_modes"] == 6
    out = json.loads(
        servoarm_cli(
            "deflection",
            "kuka-kr300-r2500-ultra",
            *map(str, HOME),
            "--wrench",
            "0",
            "0",
            "-1000",
            "0",
            "0",
            "0",
            "--json",
        ).stdout
    )
    assert set(out) >= {
        "joint_deflection",
        "tcp_deflection",
        "cartesian_stiffness",
        "gravity_joint_deflection",
        "gravity_tcp_deflection",
    }
    assert out["cartesian_stiffness"] is None and "singular" in out["stiffness_note"]
    text = servoarm_cli(
        "deflection", "kuka-kr300-r2500-ultra", *map(str, HOME), "--wrench", "0", "0", "-1000", "0", "0", "0"
    ).stdout
    assert "Cartesian stiffness: none, the Jacobian is singular" in text
    plot = tmp_path / "lowest.png"
    assert (
        servoarm_cli("modes", "kuka-kr300-r2500-ultra", *map(str, POSE), "--plot", plot, "--grid", "3").returncode == 0
    )
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = servoarm_cli("modes", "comau-nj130", "0", "0", "0", "0", "0", "0")
    assert bad.returncode == 2 and "has no elastic joint" in bad.stderr and "Traceback" not in bad.stderr


def test_nj130_elastic_is_the_nj130_with_estimated_elasticity():
    rigid, elastic = Robot.load("comau-nj130"), Robot.load("comau-nj130-elastic")
    a, b = rigid.spec.model_dump(), elastic.spec.model_dump()
    for spec in (a, b):
        for drive in spec["dynamics"]["drives"]:
            drive.pop("elasticity")
        spec.pop("name"), spec.pop("description"), spec.pop("sources")
    assert a == b  # the copy keeps every other value of the paper's robot
    assert "ESTIMATE" in elastic.sources["dynamics.drives.elasticity"]
    e = elastic.dynamics.elasticity
    assert e.stiffness[:3] == pytest.approx([1.96e6, 3.72e6, 1.48e6]) and e.elastic.all()
    # Under its own weight at P0 the estimated wrist bends by about 0.7 mrad, the arm by less.
    d = deflection(elastic, np.zeros(6), np.zeros(6))
    assert abs(d.gravity_joint_deflection[4]) == pytest.approx(54.151 / 7.8e4, rel=1e-3)
    assert np.abs(d.gravity_joint_deflection[:3]).max() < 1e-3
