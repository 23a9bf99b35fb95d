"""The forward dynamics the simulator runs (the chain's own ABA, cpp/include/servoarm/chain_dynamics.hpp)
against Pinocchio's, its oracle: ``pinocchio.aba`` on the URDF that servoarm exports (payload
merged into link 6 by Pinocchio), the rotors G^2 J_rotor as armature, on every bundled robot with
dynamics and on random robot files (random DH rows, physically valid links, drives and payload).
Link side (``forward_dynamics``) and motor side (``forward_dynamics_motor``, through the gear
and its friction) agree to 1e-12 of the largest acceleration. The elastic model's variant
(armature only on the rigid axes) is compared in C++ (cpp/tests)."""

import numpy as np
import pinocchio as pin
import pytest
import yaml

from servoarm.model.robot import Robot
from servoarm.model.robotfile import parse_robot_spec
from servoarm.model.urdf import urdf_text

from conftest import BUNDLED

TOLERANCE = 1e-12  # relative to the largest joint acceleration of a state


def pinocchio_aba(robot, armature):
    """pinocchio.aba(q, v, tau) on the robot's URDF with the given armature [kg m^2]."""
    model = pin.buildModelFromXML(urdf_text(robot))
    model.gravity.linear = robot.dynamics.gravity
    model.armature = armature
    data = model.createData()
    return lambda q, v, tau: pin.aba(model, data, q, v, tau)


def worst_differences(robot, rng, states=100):
    """The largest relative difference to Pinocchio of the link-side and of the motor-side
    forward dynamics over random states inside the joint limits."""
    dyn = robot.dynamics
    gear = dyn.drive.gear_ratio
    link_side = pinocchio_aba(robot, np.zeros(6))
    motor_side = pinocchio_aba(robot, gear**2 * dyn.drive.rotor_inertia)
    worst_link = worst_motor = 0.0
    scale = np.abs(dyn.holding_torque(np.zeros(6))).max() + 1.0  # torques of the robot's own size [Nm]
    for _ in range(states):
        q = rng.uniform(robot.lower, robot.upper)
        v, tau = rng.uniform(-2, 2, 6), rng.uniform(-scale, scale, 6)
        expected = link_side(q, v, tau + dyn.balancer_torque(q))
        worst_link = max(worst_link, np.abs(dyn.forward_dynamics(q, v, tau) - expected).max() / np.abs(expected).max())
        tau_motor = tau / gear
        # The gear friction at the motor speed G v, from servoarm's own motor-side inverse dynamics.
        friction = dyn.motor_torque(q, v, np.zeros(6)) - dyn.inverse_dynamics(q, v, np.zeros(6)) / gear
        expected = motor_side(q, v, gear * (tau_motor - friction) + dyn.balancer_torque(q))
        a = dyn.forward_dynamics_motor(q, v, tau_motor)
        worst_motor = max(worst_motor, np.abs(a - expected).max() / np.abs(expected).max())
    return worst_link, worst_motor


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_robots_agree_with_pinocchio(robots, name):
    robot = robots[name]
    if robot.dynamics is None:
        pytest.skip(f"{name} has no dynamics")
    link, motor = worst_differences(robot, np.random.default_rng(14))
    assert link < TOLERANCE and motor < TOLERANCE, (link, motor)


def random_body(rng, mass_range):
    """A physically valid body spec: principal moments from positive second moments (each at most
    the sum of the other two), turned at random; the centre of mass within 0.3 m."""
    mass = float(np.exp(rng.uniform(*np.log(mass_range))))
    second = mass * rng.uniform(1e-4, 0.05, 3)
    turn, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    i = turn @ np.diag([second[1] + second[2], second[0] + second[2], second[0] + second[1]]) @ turn.T
    inertia = {"ixx": i[0, 0], "iyy": i[1, 1], "izz": i[2, 2], "ixy": i[0, 1], "ixz": i[0, 2], "iyz": i[1, 2]}
    return {
        "mass": mass,
        "com": rng.uniform(-0.3, 0.3, 3).tolist(),
        "inertia": {k: float(x) for k, x in inertia.items()},
    }


def random_robot(rng, k: int) -> Robot:
    """A robot file with random DH rows, links (0.5 to 200 kg), drives (gear ratios of either sign,
    rotor inertias, friction), a payload on every other one, random gravity."""
    dh = [
        {
            "a": float(rng.uniform(-1, 1)),
            "d": float(rng.uniform(-1, 1)),
            "alpha": float(rng.uniform(-np.pi, np.pi)),
            "theta_offset": float(rng.uniform(-np.pi, np.pi)),
        }
        for _ in range(6)
    ]
    drives = [
        {
            "gear_ratio": float(rng.choice([-1, 1]) * rng.uniform(20, 200)),
            "rotor_inertia": float(np.exp(rng.uniform(np.log(1e-5), np.log(1e-2)))),
            "torque_constant": 1,
            "max_current": 1,
            "max_torque": 1,
            "max_speed": 1,
            "friction": {
                "viscous": float(rng.uniform(0, 0.01)),
                "coulomb": float(rng.uniform(0, 0.5)),
                "smoothing_speed": float(rng.uniform(0.01, 1)),
            },
        }
        for _ in range(6)
    ]
    gravity = 9.81 * rng.normal(size=3)
    spec = {
        "format": "servoarm-robot/1",
        "name": f"random-{k}",
        "units": {"length": "m", "angle": "rad"},
        "kinematics": {"dh": dh},
        "joints": [
            {"name": f"J{j + 1}", "position_dh": [-3.0, 3.0], "velocity": 1, "acceleration": 1} for j in range(6)
        ],
        "dynamics": {
            "gravity": (gravity / np.linalg.norm(gravity) * 9.81).tolist(),
            "links": [random_body(rng, (0.5, 200.0)) for _ in range(6)],
            "drives": drives,
        },
    }
    if k % 2:
        spec["dynamics"]["payload"] = random_body(rng, (1.0, 100.0))
    return Robot(parse_robot_spec(yaml.safe_dump(spec), f"random-{k}.yaml"))


def test_random_robots_agree_with_pinocchio():
    rng = np.random.default_rng(14)
    worst = np.zeros(2)
    for k in range(30):
        worst = np.maximum(worst, worst_differences(random_robot(rng, k), rng, states=30))
    assert worst.max() < TOLERANCE, worst
