"""Elastic joints: the robot file's elasticity block and feedback encoder, and the two-mass axes
of the simulator (energy, the rigid limit, the modal frequency, link feedback, static deflection
under a process wrench)."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import eigh

from servoarm.drives.simulate import SimulationOptions, simulate
from servoarm.drives.tuning import tune_robot
from servoarm.io.errors import ServoarmError
from servoarm.model.robot import Robot
from servoarm.io.yamlfiles import validate_mapping
from servoarm.model.robotfile import RobotSpec
from servoarm.twin.paper import paper_job


def variant(robot: Robot, elasticity=None, feedback=None, gravity=None, frictionless=False) -> Robot:
    """`robot` with per-axis `elasticity` blocks (a list of 6 dicts or None) and `feedback`
    encoders (6 of "motor", "link"), optionally another gravity [m/s^2] and no gear friction."""
    data = robot.spec.model_dump(exclude_none=True)
    dyn = data["dynamics"]
    for j, drive in enumerate(dyn["drives"]):
        if elasticity is not None and elasticity[j] is not None:
            drive["elasticity"] = elasticity[j]
        if feedback is not None:
            drive["feedback"] = feedback[j]
        if frictionless:
            drive["friction"] = {}
    if gravity is not None:
        dyn["gravity"] = list(gravity)
    return Robot(validate_mapping(RobotSpec, data, "elastic.yaml"), "elastic.yaml")


def test_without_the_block_every_joint_is_rigid(nj130):
    e = nj130.dynamics.elasticity
    assert not e.any_elastic and not e.elastic.any()
    assert np.all(np.isinf(e.stiffness)) and np.all(e.damping == 0) and np.all(e.backlash == 0)
    assert e.feedback == ("motor",) * 6


def test_the_block_gives_per_axis_values(nj130):
    blocks = [{"stiffness": 4.5e6, "damping": 2000.0, "backlash": 3e-5}, None, {"stiffness": 1e6}, None, None, None]
    e = variant(nj130, blocks, ["link", "motor", "motor", "motor", "motor", "motor"]).dynamics.elasticity
    assert e.elastic.tolist() == [True, False, True, False, False, False]
    assert e.stiffness[0] == 4.5e6 and e.stiffness[2] == 1e6 and np.isinf(e.stiffness[1])
    assert e.damping.tolist() == [2000.0, 0, 0, 0, 0, 0] and e.backlash.tolist() == [3e-5, 0, 0, 0, 0, 0]
    assert e.feedback[0] == "link" and e.any_elastic


@pytest.mark.parametrize(
    "block,feedback,needles",
    [
        ({"stiffness": 0.0}, "motor", ["dynamics.drives[1].elasticity.stiffness", "= 0.0", "greater than 0"]),
        ({"stiffness": -5e5}, "motor", ["dynamics.drives[1].elasticity.stiffness", "= -500000.0", "greater than 0"]),
        (
            {"stiffness": 1e6, "backlash": -1e-5},
            "motor",
            ["dynamics.drives[1].elasticity.backlash", "= -1e-05", "greater than or equal to 0"],
        ),
        ({"stiffness": 1e6, "damping": -1.0}, "motor", ["dynamics.drives[1].elasticity.damping", "= -1.0"]),
        (None, "link", ["dynamics.drives[1]", "feedback 'link' needs an 'elasticity' block"]),
        (None, "secondary", ["dynamics.drives[1].feedback", "'secondary'", "'motor' or 'link'"]),
        ({"stiffness": 1e6, "hardness": 2}, "motor", ["dynamics.drives[1].elasticity.hardness", "not allowed"]),
    ],
)
def test_bad_elasticity_is_refused_with_the_field(nj130, block, feedback, needles):
    with pytest.raises(ServoarmError) as info:
        variant(nj130, [None, block, None, None, None, None], ["motor", feedback, "motor", "motor", "motor", "motor"])
    for needle in needles:
        assert needle in str(info.value), str(info.value)


def test_an_elastic_joint_needs_a_rotor(nj130):
    data = nj130.spec.model_dump(exclude_none=True)
    data["dynamics"]["drives"][4].update(rotor_inertia=0.0, elasticity={"stiffness": 1e5})
    with pytest.raises(ServoarmError, match=r"elastic.yaml: field 'dynamics.drives\[4\]': .*rotor_inertia > 0"):
        validate_mapping(RobotSpec, data, "elastic.yaml")


# -- the simulator --------------------------------------------------------------------------


def uncontrolled(robot: Robot) -> list:
    """Controllers that give no torque at all (zero gains), so the motors turn freely."""
    return [replace(t, K_P=0.0, K_v=0.0, T_n=None) for t in tune_robot(robot, "consistent")]


def held(robot: Robot, q, seconds: float) -> np.ndarray:
    """Targets that hold the joint vector q (6,) [rad] for `seconds`, at the robot's T_Ax."""
    n = int(round(seconds / robot.dynamics.sample_times.position)) + 1
    return np.tile(np.asarray(q, float), (n, 1))


def spring_energy(robot: Robot, deflection: np.ndarray) -> np.ndarray:
    """c * integral_0^x phi over the elastic axes [J] (docs/robot-files.md), by quadrature of the
    documented dead zone phi, per row of deflections x = theta - q (n, 6) [rad]."""
    e = robot.dynamics.elasticity
    total = np.zeros(len(deflection))
    for j in np.flatnonzero(e.elastic):
        half, width = e.backlash[j] / 2, e.backlash[j] / 10

        def phi(x):
            return x + (np.hypot(x - half, width) - np.hypot(x + half, width)) / 2

        total += e.stiffness[j] * np.array([quad(phi, 0.0, x, epsabs=0, epsrel=1e-10)[0] for x in deflection[:, j]])
    return total


def total_energy(robot: Robot, r) -> np.ndarray:
    """Links (kinetic, gravity, balancer), rotors G^2 J_rotor omega^2 / 2 and springs [J] per log row."""
    dyn = robot.dynamics
    links = np.array([sum(dyn.energy(q, v)) for q, v in zip(r.q, r.v)])
    rotors = 0.5 * np.sum(dyn.drive.gear_ratio**2 * dyn.drive.rotor_inertia * r.motor_velocity**2, axis=1)
    return links + rotors + spring_energy(robot, r.motor_angle - r.q)


NJ130_STIFFNESS = [5e6, 5e6, 3e6, 2e4, 2e4, 2e4]  # Nm/rad, of the order of robots of its class


def springs(robot: Robot, q, stiffness=None, hz=None, zeta=0.0) -> list[dict]:
    """Elasticity blocks for all six joints: the given stiffness [Nm/rad] or the one that makes
    each joint's own two-mass frequency `hz` at q (link inertia 1 / (M^-1)_ii, rotor G^2 J_rotor),
    with the damping of ratio `zeta` for that two-mass."""
    dyn = robot.dynamics
    reduced = 1 / (np.diag(np.linalg.inv(dyn.mass_matrix(q))) + 1 / (dyn.drive.gear_ratio**2 * dyn.drive.rotor_inertia))
    c = np.asarray(stiffness, float) if stiffness is not None else reduced * (2 * np.pi * hz) ** 2
    return [{"stiffness": float(k), "damping": float(2 * zeta * np.sqrt(k * m))} for k, m in zip(c, reduced)]


def test_an_undamped_uncontrolled_elastic_robot_keeps_its_energy(nj130):
    # Frictionless, no damping, no motor torque: the robot falls from its rest pose under gravity
    # for 10 s, springs and play (3e-4 rad on axes 1-3) included. RK4 at the step the simulator
    # chooses (one per T_Ai here).
    blocks = [{"stiffness": c, "backlash": 3e-4 if j < 3 else 0.0} for j, c in enumerate(NJ130_STIFFNESS)]
    robot = variant(nj130, blocks, frictionless=True)
    start = [0.3, 0.2, 0.1, 0.5, -0.6, 0.2]
    r = simulate(
        robot,
        uncontrolled(robot),
        held(robot, start, 10.0),
        SimulationOptions(integrator="rk4", start_from_holding=False, log_every=8),
    )
    energy = total_energy(robot, r)
    exchanged = np.ptp([robot.dynamics.energy(q, v)[1] for q, v in zip(r.q, r.v)])  # gravity's share [J]
    assert np.abs(r.q - r.q[0]).max() > 1.0 and exchanged > 1e3  # it really fell,
    assert np.abs(r.motor_angle - r.q)[:, :3].max() > 3e-4  # and the springs went through their play
    drift = np.abs(energy - energy[0]).max()
    assert drift <= 1e-6 * exchanged, (drift, exchanged)


def test_very_stiff_joints_reproduce_the_rigid_twin(nj130):
    # The paper's P1 -> P2 job, rigid and with every joint a spring whose own frequency is 500 Hz
    # (damping ratio 0.7), well above the speed loops' crossover (about 130 Hz; with less damping
    # the light rotor of axis 2 against its heavy arm makes the loop tuned for a rigid robot ring).
    # The elastic link lags its motor by the spring's deflection x = tau_s / c (overshooting it
    # by 5 % at that damping), and the motor's own motion differs from the rigid axis' by as much
    # again at most (its loop sees the same torques): |q_elastic - q_rigid| <= 2 max|tau_s| / c.
    job = paper_job(nj130)
    plan = job.plan()
    rigid = simulate(nj130, job.controllers, plan.q, job.options, v_targets=plan.qd, a_targets=plan.qdd)
    robot = variant(nj130, springs(nj130, plan.q[0], hz=500.0, zeta=0.7))
    stiffness = robot.dynamics.elasticity.stiffness
    elastic = simulate(robot, job.controllers, plan.q, job.options, v_targets=plan.qd, a_targets=plan.qdd)
    assert elastic.q.shape == rigid.q.shape
    bound = 2 * np.abs(elastic.spring_torque).max(axis=0) / stiffness
    gap = np.abs(elastic.q - rigid.q).max(axis=0)
    assert np.all(gap <= bound), (gap, bound)
    assert np.abs(elastic.motor_angle - elastic.q).max() > 1e-7  # the springs did deflect
    tcp_gap = np.linalg.norm(nj130.fk_batch(elastic.q)[:, :3, 3] - nj130.fk_batch(rigid.q)[:, :3, 3], axis=1).max()
    assert tcp_gap < 1e-4  # [m]


def modal_frequency(robot: Robot, q) -> float:
    """The one non-zero natural frequency [rad/s] of a robot with one elastic joint and free
    motors at q [rad]: det(K - w^2 M) = 0 on the link angles and that joint's motor angle, with
    M = [[M(q) + G^2 J_rotor on the rigid axes, 0], [0, G^2 J_rotor]] and K the spring c."""
    dyn = robot.dynamics
    (j,) = np.flatnonzero(dyn.elasticity.elastic)
    rotor = dyn.drive.gear_ratio**2 * dyn.drive.rotor_inertia
    mass = np.zeros((7, 7))
    mass[:6, :6] = dyn.mass_matrix(q) + np.diag(np.where(dyn.elasticity.elastic, 0.0, rotor))
    mass[6, 6] = rotor[j]
    c = dyn.elasticity.stiffness[j]
    stiffness = np.zeros((7, 7))
    stiffness[np.ix_([j, 6], [j, 6])] = [[c, -c], [-c, c]]
    return float(np.sqrt(eigh(stiffness, mass, eigvals_only=True).max()))


def crossing_frequency(t, x) -> float:
    """The frequency [rad/s] of an oscillating signal from its upward zero crossings (interpolated)."""
    k = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    crossings = t[k] - x[k] * (t[k + 1] - t[k]) / (x[k + 1] - x[k])
    return 2 * np.pi * (len(crossings) - 1) / (crossings[-1] - crossings[0])


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_one_elastic_axis_rings_at_its_modal_frequency(nj130, integrator):
    # Axis 2 elastic, the rest rigid, no gravity, no friction, no motor torque: released from a
    # deflection of 1e-4 rad, the spring rings at the one non-zero frequency of the linearised
    # model. Semi-implicit Euler's frequency is off by (h w)^2 / 24 (RK4's by (h w)^4 / 120);
    # the counting resolves about 1e-5 over a second.
    robot = variant(nj130, [None, {"stiffness": 2e6}, None, None, None, None], gravity=[0, 0, 0], frictionless=True)
    start = np.array([0.0, 0.3, -0.2, 0.0, 0.5, 0.0])
    x0 = 1e-4
    r = simulate(
        robot,
        uncontrolled(robot),
        held(robot, start, 1.0),
        SimulationOptions(integrator=integrator, initial_deflection=(0, x0, 0, 0, 0, 0)),
    )
    expected = modal_frequency(robot, r.q[0])
    h = robot.dynamics.sample_times.current / r.substeps
    error = (h * expected) ** 2 / 24 if integrator == "euler" else (h * expected) ** 4 / 120
    measured = crossing_frequency(r.t, r.motor_angle[:, 1] - r.q[:, 1])
    assert measured == pytest.approx(expected, rel=error + 2e-5)
    assert 2 * np.pi / expected * 20 < 1.0  # at least 20 periods counted


@pytest.mark.parametrize("feedback", ["motor", "link"])
def test_the_configured_encoder_closes_the_position_loop(nj130, feedback):
    # Axes 2 and 3 elastic, holding a pose against gravity: the PI loops bring the encoder they
    # read to the target, and the other side of the spring sits off it by the static deflection
    # tau_hold / c.
    blocks = [None, {"stiffness": 2e6, "damping": 3000.0}, {"stiffness": 1e6, "damping": 2000.0}, None, None, None]
    robot = variant(nj130, blocks, ["motor", feedback, feedback, "motor", "motor", "motor"])
    target = np.array([0.1, 0.4, -0.3, 0.2, 0.6, 0.1])
    r = simulate(robot, None, held(robot, target, 1.5))
    q, theta = r.q[-1], r.motor_angle[-1]
    deflection = robot.dynamics.holding_torque(q)[1:3] / robot.dynamics.elasticity.stiffness[1:3]
    assert np.all(np.abs(deflection) > 1e-4)  # well above what the loops leave
    read, other = (q, theta) if feedback == "link" else (theta, q)
    assert np.abs(read[1:3] - target[1:3]).max() < 1e-7
    assert (theta - q)[1:3] == pytest.approx(deflection, rel=1e-6)
    assert np.abs(other[1:3] - target[1:3]) == pytest.approx(np.abs(deflection), rel=1e-6)


def wrench_step(n: int, wrench, from_row: int) -> np.ndarray:
    """A wrench series (n, 6): zero, then `wrench` from row `from_row` on."""
    w = np.zeros((n, 6))
    w[from_row:] = wrench
    return w


WRENCH = np.array([400.0, -300.0, 600.0, 40.0, 20.0, -30.0])  # N, Nm at the TCP, world frame


def test_a_wrench_deflects_elastic_joints_by_the_compliance(nj130):
    # No gravity; a wrench step at 0.2 s. Once the loops have settled the motors are back at
    # their targets and the links sit at q = target + K^-1 J(q)^T w.
    # Damping ratio 0.5: the springs' frequencies (40-110 Hz) lie below the speed loops'
    # crossover, which their tuning for a rigid robot leaves poorly damped otherwise.
    target = np.array([0.2, 0.3, -0.1, 0.3, 0.7, -0.2])
    robot = variant(nj130, springs(nj130, target, NJ130_STIFFNESS, zeta=0.5), gravity=[0, 0, 0])
    targets = held(robot, target, 2.0)
    r = simulate(robot, None, targets, wrench=wrench_step(len(targets), WRENCH, 50))
    q = r.q[-1]
    expected = robot.jacobian(q).T @ WRENCH / robot.dynamics.elasticity.stiffness
    assert np.abs(r.motor_angle[-1] - target).max() < 1e-8
    assert q - target == pytest.approx(expected, rel=1e-5, abs=1e-10)
    assert np.abs(expected).max() > 1e-3  # the wrist gives
    tcp_shift = robot.fk(q).position - robot.fk(target).position
    assert tcp_shift @ WRENCH[:3] > 0  # the TCP yields to the force


def test_a_wrench_on_a_rigid_robot_is_held_by_the_motors(nj130):
    robot = variant(nj130, gravity=[0, 0, 0])
    target = np.array([0.2, 0.3, -0.1, 0.3, 0.7, -0.2])
    targets = held(robot, target, 1.5)
    r = simulate(robot, None, targets, wrench=wrench_step(len(targets), WRENCH, 50))
    assert r.motor_angle is None and r.substeps == 1
    assert np.abs(r.q[-1] - target).max() < 1e-8
    expected = -robot.jacobian(r.q[-1]).T @ WRENCH / robot.dynamics.drive.gear_ratio
    assert r.motor_torque[-1] == pytest.approx(expected, rel=1e-6, abs=1e-9)
    assert np.abs(r.q[40] - target).max() < 1e-12  # nothing moved before the step


def test_too_stiff_a_joint_is_refused_with_its_axis(nj130):
    robot = variant(nj130, [None, None, None, None, None, {"stiffness": 1e9}])
    with pytest.raises(ServoarmError) as info:
        simulate(robot, None, held(robot, np.zeros(6), 0.1))
    message = str(info.value)
    for needle in ("axis 6", "stiffness 1e+09 Nm/rad", "Hz", "more than max_substeps = 64"):
        assert needle in message, message
    r = simulate(robot, None, held(robot, np.zeros(6), 0.1), SimulationOptions(max_substeps=1000))
    assert r.substeps > 64


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({"wrench": np.zeros((3, 6))}, "wrench: shape (3, 6) is not (26, 6)"),
        ({"wrench": np.full((26, 6), np.nan)}, "wrench: has a non-finite value"),
        ({"motor_torque_feedforward": np.zeros((26, 5))}, "motor_torque_feedforward: shape (26, 5)"),
        ({"options": SimulationOptions(initial_deflection=(0, 1))}, "initial_deflection = (0, 1): must be 6"),
        ({"options": SimulationOptions(substeps=4, max_substeps=2)}, "max_substeps = 2: must be >= substeps = 4"),
    ],
)
def test_bad_process_inputs_are_refused(nj130, kwargs, needle):
    with pytest.raises(ServoarmError) as info:
        simulate(nj130, None, held(nj130, np.zeros(6), 0.1), **kwargs)
    assert needle in str(info.value)


def test_the_motor_torque_feedforward_adds_to_the_command(nj130):
    # A constant extra torque on axis 1 of a robot at rest: the speed controller's integral takes
    # it back, so the command carries it at first and the sum returns to the holding torque.
    targets = held(nj130, np.zeros(6), 1.0)
    extra = np.zeros((len(targets), 6))
    extra[:, 0] = 2.0
    r = simulate(nj130, None, targets, motor_torque_feedforward=extra)
    base = simulate(nj130, None, targets)
    assert r.torque_command[2, 0] - base.torque_command[2, 0] == pytest.approx(2.0, abs=1e-9)
    assert abs(r.torque_command[-1, 0] - base.torque_command[-1, 0]) < 1e-3


def test_the_kr300_runs_at_the_default_step(robots):
    # The bundled KR300: published stiffness and play on all six joints, link encoders on axes
    # 1-3, and a friction law whose slope at standstill (278 Nm s/rad on axis 2) no explicit step
    # of 125 us could follow on a rotor of 0.0118 kg m^2 alone: the motor sides take it linearly
    # implicitly, at one step per T_Ai. Holding its home pose, the loops bring axes 1-3's links
    # and axes 4-6's motors to the target, and the springs carry the holding torques. Closed on
    # the link encoder through springs damped at 5 %, the position loops need a tenth of the
    # rigid tuning's K_v (with all of it they go unstable after about 1.5 s, as such
    # non-collocated loops do).
    robot = robots["kuka-kr300-r2500-ultra"]
    home = np.radians([0.0, -90.0, 90.0, 0.0, 0.0, 0.0])
    controllers = [replace(t, K_v=0.1 * t.K_v) for t in tune_robot(robot, "consistent")]
    r = simulate(robot, controllers, held(robot, home, 3.0))
    assert r.substeps == 1
    link = np.array([f == "link" for f in robot.dynamics.elasticity.feedback])
    assert link.tolist() == [True] * 3 + [False] * 3
    # (axes 1-3 carry their gear friction on the link side: its steep zero crossing slows the last creep)
    assert np.abs(r.q[-1, link] - home[link]).max() < 1e-6
    assert np.abs(r.motor_angle[-1, ~link] - home[~link]).max() < 1e-7
    # The springs carry the holding torques, and on axes 1-3 the link-side gear friction at the
    # links' last (creeping) speed as well: G f(G q'), f the motor-side law.
    dyn = robot.dynamics
    q, v, zero = r.q[-1], r.v[-1], np.zeros(6)
    friction = dyn.motor_torque(q, v, zero) - dyn.inverse_dynamics(q, v, zero) / dyn.drive.gear_ratio
    behind = np.array([d.friction_side == "link" for d in dyn.spec.drives])
    holding = dyn.holding_torque(q) + np.where(behind, dyn.drive.gear_ratio * friction, 0.0)
    assert r.spring_torque[-1] == pytest.approx(holding, rel=1e-4, abs=1e-2)
    assert abs(r.motor_angle[-1, 4] - r.q[-1, 4]) > 0.03  # the soft wrist sags (README: about 0.05 rad)


@pytest.mark.parametrize("side", ["motor", "link"])
def test_the_spring_carries_a_link_side_friction(nj130, side):
    # Axis 1 elastic, no gravity, turning at a constant 0.2 rad/s: with the gear friction on the
    # link side the spring carries it, tau_s = G f(G q'); on the motor side the rotor meets it
    # and the spring carries only the link's inertia, nothing at constant speed.
    data = nj130.spec.model_dump(exclude_none=True)
    data["dynamics"]["gravity"] = [0.0, 0.0, 0.0]
    drive = data["dynamics"]["drives"][0]
    drive.update(
        elasticity={"stiffness": 5e6, "damping": 2e4}, friction={"viscous": 0.05, "coulomb": 0.3}, friction_side=side
    )
    robot = Robot(validate_mapping(RobotSpec, data, "elastic.yaml"), "elastic.yaml")
    assert robot.dynamics.elasticity.friction_side[0] == side
    t = np.arange(0.0, 2.0 + 1e-9, robot.dynamics.sample_times.position)
    targets = np.zeros((len(t), 6))
    targets[:, 0] = 0.2 * t
    speeds = np.zeros_like(targets)
    speeds[:, 0] = 0.2
    r = simulate(robot, None, targets, SimulationOptions(velocity_feedforward=1.0), v_targets=speeds)
    k = np.searchsorted(r.t, 1.5)
    g = robot.dynamics.drive.gear_ratio[0]
    w = g * r.v[k, 0]
    friction = g * (0.05 * w + 0.3 * np.tanh(w / 0.1))  # joint side [Nm], docs/robot-files.md
    assert r.v[k, 0] == pytest.approx(0.2, rel=1e-3)
    if side == "link":
        assert r.spring_torque[k, 0] == pytest.approx(friction, rel=1e-3)
    else:
        assert abs(r.spring_torque[k, 0]) < 1e-3 * friction
