"""Dynamics on Pinocchio: the paper's Table 4, consistency of the algorithms, energy,
an independent check against robotics-toolbox-python's Puma 560, URDF export and import."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from servoarm.model.dynamics import BodyInertia
from servoarm.io.errors import ServoarmError
from servoarm.model.robot import Robot
from servoarm.model.robotfile import parse_robot_spec
from servoarm.model.urdf import export_urdf, link_bodies_from_urdf

DATA = Path(__file__).parent / "data"
TABLE4_SIMULATION = np.array([0, -6, -5.741, 0, -1.572, 0])  # motor side, Nm, at P0
TABLE4_ROBOT = np.array([0.1, -5.89, -5.94, 0, -1.52, 0.02])


def test_holding_torques_at_p0_match_table_4(nj130):
    tau = nj130.dynamics.motor_holding_torque(np.zeros(6))
    nonzero = TABLE4_SIMULATION != 0
    assert np.all(np.abs(tau[nonzero] / TABLE4_SIMULATION[nonzero] - 1) < 0.01)
    assert np.all(np.abs(tau[~nonzero]) < 1e-9)  # the paper's zeros: no gravity torque on axes 1, 4, 6
    # Against the real robot the deviation is that of the paper's own model (within 0.25 Nm).
    assert np.abs(tau - TABLE4_ROBOT).max() < 0.25


def test_axis_1_inertia_is_the_one_table_2_implies(nj130):
    # K_P = J / (2 T_N): 6.3934 Nms/rad with T_N = 0.61 ms gives J = 7.8e-3 kg m^2 (cascade-tuning.md).
    assert nj130.dynamics.motor_side_inertia(np.zeros(6))[0] == pytest.approx(7.8e-3, rel=0.01)
    assert nj130.dynamics.drive.torque_constant[0] == 1.23


def _balanced_robot():
    spec = yaml.safe_load((DATA / "puma560.yaml").read_text())
    spec["dynamics"]["balancer"] = {
        "point_on_link1": [0.0, -0.3, 0.0],
        "point_on_link2": [-0.2, 0.05, 0.0],
        "stiffness": 2000.0,
        "free_length": 0.1,
    }
    return Robot(parse_robot_spec(yaml.safe_dump(spec), "puma-balanced"))


@pytest.fixture(scope="module")
def puma():
    return Robot.from_file(DATA / "puma560.yaml")


@pytest.mark.parametrize("robot_name", ["comau-nj130", "puma", "balanced"])
def test_forward_dynamics_inverts_inverse_dynamics(robot_name, robots, puma):
    robot = {"comau-nj130": robots.get("comau-nj130"), "puma": puma, "balanced": _balanced_robot()}[robot_name]
    dyn = robot.dynamics
    rng = np.random.default_rng(1)
    for _ in range(200):
        q, v, a = rng.uniform(robot.lower, robot.upper), rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)
        assert np.abs(dyn.forward_dynamics(q, v, dyn.inverse_dynamics(q, v, a)) - a).max() < 1e-9
        assert np.abs(dyn.forward_dynamics_motor(q, v, dyn.motor_torque(q, v, a)) - a).max() < 1e-9
        m = dyn.mass_matrix(q)
        assert np.allclose(m, m.T, atol=0) and np.all(np.linalg.eigvalsh(m) > 0)
        # M a = RNEA(q, 0, a) - RNEA(q, 0, 0): the mass matrix and RNEA agree.
        assert np.abs(m @ a - (dyn.inverse_dynamics(q, 0 * v, a) - dyn.inverse_dynamics(q, 0 * v, 0 * a))).max() < 1e-9


def _rk4_energy_drift(robot, q, v, dt, seconds):
    dyn = robot.dynamics
    zero = np.zeros(6)

    def f(x):
        return np.concatenate([x[6:], dyn.forward_dynamics(x[:6], x[6:], zero)])

    def energy(x):
        return sum(dyn.energy(x[:6], x[6:]))

    x = np.concatenate([q, v])
    e0 = energy(x)
    worst, kinetic = 0.0, 0.0
    for _ in range(int(round(seconds / dt))):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        worst = max(worst, abs(energy(x) - e0))
        kinetic = max(kinetic, dyn.energy(x[:6], x[6:])[0])
    # Relative to the largest kinetic energy of the run: the energy that changes form, free of
    # the arbitrary zero of the potential.
    return worst / kinetic, x


@pytest.mark.parametrize("robot_name", ["comau-nj130", "balanced"])
def test_passive_robot_keeps_its_energy(robot_name, robots):
    robot = robots["comau-nj130"] if robot_name == "comau-nj130" else _balanced_robot()
    q0 = np.array([0.3, 0.4, -0.2, 0.5, 0.6, 0.1])
    v0 = np.array([0.5, -0.3, 0.4, 1.0, -0.8, 1.5])
    drift, x = _rk4_energy_drift(robot, q0, v0, dt=5e-4, seconds=10.0)
    assert drift < 1e-6
    assert np.abs(x[:6] - q0).max() > 0.5  # it did move a lot (it falls freely)


def test_puma_560_against_robotics_toolbox(puma):
    # robotics-toolbox-python tests/test_DHRobot.py test_rne (decimal=4): rne includes motor
    # inertia G^2 Jm qdd and friction G^2 B qd + |G| Tc; here that is G * (motor torque).
    dyn = puma.dynamics
    qn = np.array([0, np.pi / 4, np.pi, 0, np.pi / 4, 0])
    z, o = np.zeros(6), np.ones(6)
    g = dyn.drive.gear_ratio
    expected = {
        (0, 0): [-0.0000, 31.6399, 6.0351, 0.0000, 0.0283, 0],
        (0, 1): [3.35311, 36.0025, 7.42596, 0.190043, 0.203441, 0.194133],
        (1, 1): [32.4952, 60.867, 17.7436, 1.45452, 1.29911, 0.713781],
        (1, 0): [29.1421, 56.5044, 16.3528, 1.26448, 1.12392, 0.519648],
    }
    for (vel, acc), tau in expected.items():
        got = g * dyn.motor_torque(qn, o if vel else z, o if acc else z)
        assert np.abs(got - tau).max() < 1e-4
    # test_inertia: the mass matrix with the motor inertias G^2 Jm on the diagonal.
    inertia = np.array(
        [
            [3.6594, -0.4044, 0.1006, -0.0025, 0.0000, -0.0000],
            [-0.4044, 4.4137, 0.3509, 0.0000, 0.0024, 0.0000],
            [0.1006, 0.3509, 0.9378, 0.0000, 0.0015, 0.0000],
            [-0.0025, 0.0000, 0.0000, 0.1925, 0.0000, 0.0000],
            [0.0000, 0.0024, 0.0015, 0.0000, 0.1713, 0.0000],
            [-0.0000, 0.0000, 0.0000, 0.0000, 0.0000, 0.1941],
        ]
    )
    m = dyn.mass_matrix(qn) + np.diag(g**2 * dyn.drive.rotor_inertia)
    assert np.abs(m - inertia).max() < 1e-4
    # Without gravity (t4 of test_rne).
    spec = yaml.safe_load((DATA / "puma560.yaml").read_text())
    spec["dynamics"]["gravity"] = [0, 0, 0]
    free = Robot(parse_robot_spec(yaml.safe_dump(spec), "puma-no-gravity")).dynamics
    got = g * free.motor_torque(qn, o, o)
    assert np.abs(got - [32.4952, 29.2271, 11.7085, 1.45452, 1.27086, 0.713781]).max() < 1e-4


def test_a_payload_gives_another_dynamics_and_leaves_this_one(nj130):
    dyn = nj130.dynamics
    q = np.array([0.2, 0.5, -0.3, 0.4, -0.6, 0.7])
    before = dyn.holding_torque(q)
    mass = 130.0
    loaded = dyn.with_payload(BodyInertia.point_mass(mass, nj130.tool[:3, 3]))  # at the TCP
    after = loaded.holding_torque(q)
    # A point mass at the TCP adds -J_v^T (m g) (the Jacobian's linear rows at the TCP).
    expected = -nj130.jacobian(q)[:3].T @ (mass * dyn.gravity)
    assert np.abs((after - before) - expected).max() < 1e-9
    assert dyn.payload is None and np.array_equal(dyn.holding_torque(q), before)  # this one unchanged
    assert loaded.model is dyn.model  # the model is shared, only the workspace is new
    assert np.array_equal(loaded.with_payload(None).holding_torque(q), before)


def test_balancer_torque_is_the_spring_energy_gradient():
    robot = _balanced_robot()
    dyn = robot.dynamics
    for q2 in np.linspace(-1.5, 1.5, 13):
        q = np.array([0.1, q2, 0.3, 0, 0, 0])
        h = 1e-6
        dq = np.zeros(6)
        dq[1] = h
        # The potential energy includes the spring; gravity's part is g(q) = dV_gravity/dq.
        dv = (dyn.energy(q + dq, np.zeros(6))[1] - dyn.energy(q - dq, np.zeros(6))[1]) / (2 * h)
        gravity_only = dyn.holding_torque(q) + dyn.balancer_torque(q)
        assert dyn.balancer_torque(q)[1] == pytest.approx(-(dv - gravity_only[1]), abs=1e-5)
    assert np.count_nonzero(dyn.balancer_torque(q)) == 1


def test_friction_has_a_smooth_zero_crossing(puma):
    dyn = puma.dynamics
    q, zero = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]), np.zeros(6)
    g = dyn.drive.gear_ratio
    spec = puma.spec.dynamics.drives
    for v in (1e-9, 1e-6, 1e-3, 1.0):
        # Gravity and the Coriolis terms (even in v) cancel in the difference; friction is odd.
        friction = (dyn.motor_torque(q, np.full(6, v), zero) - dyn.motor_torque(q, np.full(6, -v), zero)) / 2
        for i, d in enumerate(spec):
            w = g[i] * v
            expected = d.friction.viscous * w + d.friction.coulomb * np.tanh(w / d.friction.smoothing_speed)
            assert friction[i] == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert np.abs(dyn.motor_torque(q, zero, zero) - dyn.holding_torque(q) / g).max() < 1e-12  # none at rest


def test_stribeck_friction():
    spec = yaml.safe_load((DATA / "puma560.yaml").read_text())
    spec["dynamics"]["drives"][0]["friction"].update(stribeck=0.2, stribeck_speed=2.0, smoothing_speed=0.01)
    dyn = Robot(parse_robot_spec(yaml.safe_dump(spec), "stribeck")).dynamics
    q, zero = np.zeros(6), np.zeros(6)
    g = dyn.drive.gear_ratio[0]
    for w in (0.05, 1.0, 2.0, 10.0):  # motor speeds [rad/s]
        v = np.r_[w / g, 0, 0, 0, 0, 0]
        friction = (dyn.motor_torque(q, v, zero) - dyn.motor_torque(q, -v, zero))[0] / 2
        expected = 1.48e-3 * w + (0.395 + 0.2 * np.exp(-((w / 2.0) ** 2))) * np.tanh(w / 0.01)
        assert friction == pytest.approx(expected, rel=1e-9)


def test_urdf_export_opens_in_pinocchio_with_the_same_dynamics(nj130, tmp_path):
    path = tmp_path / "nj130.urdf"
    dyn = nj130.dynamics
    rng = np.random.default_rng(4)
    for payload in (None, BodyInertia(25.0, np.array([0.01, -0.02, 0.15]), np.diag([0.3, 0.4, 0.2]))):
        robot = nj130.with_payload(payload)
        export_urdf(robot, path)
        model = pin.buildModelFromUrdf(str(path))
        data = model.createData()
        dyn = robot.dynamics
        for q in rng.uniform(nj130.lower, nj130.upper, (20, 6)):
            assert np.abs(pin.computeGeneralizedGravity(model, data, q) - dyn.holding_torque(q)).max() < 1e-9
            m = pin.crba(model, data, q)
            m = np.triu(m) + np.triu(m, 1).T
            assert np.abs(m - dyn.mass_matrix(q)).max() < 1e-9
            pin.framesForwardKinematics(model, data, q)
            tcp = data.oMf[model.getFrameId("tcp")].homogeneous
            assert np.abs(tcp - nj130.fk(q).matrix).max() < 1e-12


def test_urdf_import_gives_back_the_inertias(nj130, tmp_path):
    path = tmp_path / "nj130.urdf"
    export_urdf(nj130, path)
    for body, original in zip(link_bodies_from_urdf(nj130, path), nj130.dynamics.links):
        assert body.mass == pytest.approx(original.mass, abs=1e-12)
        assert np.abs(body.com - original.com).max() < 1e-12
        assert np.abs(body.inertia - original.inertia).max() < 1e-12


def test_urdf_import_checks_the_kinematics(robots, nj130, tmp_path):
    path = tmp_path / "nj130.urdf"
    export_urdf(nj130, path)
    with pytest.raises(ServoarmError, match="does not move like DH joint"):
        link_bodies_from_urdf(robots["abb-irb2400"], path)
    (tmp_path / "bad.urdf").write_text("<robot name='x'><link name='a'/></robot>")
    with pytest.raises(ServoarmError, match="a chain of 6 revolute joints is needed"):
        link_bodies_from_urdf(nj130, tmp_path / "bad.urdf")


@pytest.mark.parametrize(
    "edit,needle",
    [
        (lambda d: d["links"][0].update(mass=-1), "dynamics.links[0].mass"),
        (lambda d: d["links"][1]["inertia"].update(ixy=50.0), "must not be negative"),
        (lambda d: d["drives"][2].update(gear_ratio=0), "dynamics.drives[2].gear_ratio"),
        (lambda d: d["drives"][3].update(torque_constant=0), "dynamics.drives[3].torque_constant"),
    ],
)
def test_bad_dynamic_data_is_refused(edit, needle):
    spec = yaml.safe_load((DATA / "puma560.yaml").read_text())
    edit(spec["dynamics"])
    with pytest.raises(ServoarmError) as info:
        parse_robot_spec(yaml.safe_dump(spec), "p.yaml")
    assert needle in str(info.value)


def test_robot_without_dynamics_says_so(robots):
    with pytest.raises(ServoarmError, match="has no 'dynamics' block"):
        robots["abb-irb2400"].require_dynamics()


def test_urdf_export_opens_in_mujoco_with_the_same_dynamics(nj130, tmp_path):
    import mujoco

    path = tmp_path / "nj130.urdf"
    export_urdf(nj130, path)
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    assert model.nq == 6 and np.allclose(model.jnt_range, np.c_[nj130.lower, nj130.upper])
    for q in np.random.default_rng(5).uniform(nj130.lower, nj130.upper, (10, 6)):
        data.qpos[:] = q
        data.qvel[:] = 0
        mujoco.mj_forward(model, data)
        assert np.abs(data.qfrc_bias - nj130.dynamics.holding_torque(q)).max() < 1e-9
        m = np.zeros((6, 6))
        mujoco.mj_fullM(model, data, m)
        assert np.abs(m - nj130.dynamics.mass_matrix(q)).max() < 1e-9


bodies = st.fixed_dictionaries(
    {
        "mass": st.floats(0.1, 200.0),
        "com": st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3),
        "inertia": st.tuples(st.floats(0.01, 5.0), st.floats(0.01, 5.0), st.floats(0.01, 5.0)).map(
            lambda m: {"ixx": m[1] + m[2], "iyy": m[0] + m[2], "izz": m[0] + m[1]}
        ),  # physical moments
    }
)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(bodies, min_size=6, max_size=6),
    st.lists(st.floats(10.0, 300.0), min_size=6, max_size=6),
    st.floats(-0.3, 0.3),
    st.floats(0.2, 1.2),
    st.floats(0.2, 1.2),
)
def test_aba_and_rnea_agree_on_random_robots(links, gears, b, c2, c3):
    spec = yaml.safe_load((DATA / "puma560.yaml").read_text())
    spec["kinematics"] = {
        "opw": {
            "opw_kinematics_geometric_parameters": {
                "a1": 0.2,
                "a2": -0.1,
                "b": b,
                "c1": 0.5,
                "c2": c2,
                "c3": c3,
                "c4": 0.1,
            }
        }
    }
    spec["dynamics"]["links"] = links
    for drive, g in zip(spec["dynamics"]["drives"], gears):
        drive.update(gear_ratio=g, rotor_inertia=1e-4)
    robot = Robot(parse_robot_spec(yaml.safe_dump(spec), "random"))
    dyn = robot.dynamics
    rng = np.random.default_rng(2)
    for _ in range(10):
        q, v, a = rng.uniform(-3, 3, 6), rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)
        scale = 1.0 + np.abs(a).max()
        assert np.abs(dyn.forward_dynamics(q, v, dyn.inverse_dynamics(q, v, a)) - a).max() < 1e-9 * scale
        assert np.abs(dyn.forward_dynamics_motor(q, v, dyn.motor_torque(q, v, a)) - a).max() < 1e-9 * scale


def test_the_model_and_its_workspace_hand_out_copies(nj130):
    """The C++ model is immutable and shared by every run's workspace: what it hands out are
    copies, so writing into them changes nothing that computes."""
    dyn = nj130.dynamics
    q = np.array([0.2, -0.4, 0.3, 0.1, 0.5, -0.2])
    before = dyn.motor_torque(q, np.ones(6), np.zeros(6))
    drives = dyn.model.drives
    drives[1].gear_ratio = 0.0
    drives[1].friction.viscous = 1e6
    dyn.model.gravity[2] = np.nan
    dyn.workspace().payload.mass = 1e9
    assert dyn.model.drives[1].gear_ratio == nj130.dynamics.drive.gear_ratio[1]
    assert np.all(np.isfinite(dyn.model.gravity))
    assert np.array_equal(dyn.motor_torque(q, np.ones(6), np.zeros(6)), before)
