"""The bundled KUKA KR300 R2500 ultra against its published model and its real recordings
(data/kuka-kr300): holding torques, the hydraulic counterbalance, the friction law with its
asymmetric offset and second tanh term, and the motor torques along recordings A and B, which
must match the README's baseline (R^2 / RMSE per axis) for the published model."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from servoarm.model.dynamics import BodyInertia
from servoarm.model.robot import Robot
from servoarm.io.signals import savgol_derivatives
from servoarm.twin.replay import fit_errors, motor_torque_along

DATA = Path(__file__).resolve().parents[1] / "data" / "kuka-kr300"
MODEL = yaml.safe_load((DATA / "kr300-model.yaml").read_text())
DATA_TO_DH = np.radians([0, -90, 90, 0, 0, 0])  # README "Angle conventions": q_model = q_data + this
HOME = DATA_TO_DH

# README "Baseline": RMSE [Nm] and R^2 per axis of the published model (151.2 kg, identified
# friction), link encoders on axes 1-3, Savitzky-Golay 41 / 11 samples, moving window 1.8-8.2 s.
BASELINE = {
    ("A", "moving"): ([0.847, 1.066, 0.947, 0.330, 0.461, 0.270], [0.960, 0.970, 0.945, 0.856, 0.887, 0.977]),
    ("B", "moving"): ([0.726, 0.874, 1.020, 0.335, 0.484, 0.177], [0.954, 0.973, 0.955, 0.808, 0.823, 0.975]),
    ("A", "full"): ([0.968, 1.684, 1.774, 0.395, 0.450, 0.343], [0.925, 0.895, 0.793, 0.750, 0.859, 0.947]),
    ("B", "full"): ([0.865, 1.548, 1.656, 0.394, 0.654, 0.340], [0.909, 0.882, 0.861, 0.701, 0.575, 0.888]),
}


@pytest.fixture(scope="module")
def kr300():
    return Robot.load("kuka-kr300-r2500-ultra")


def recording(name):
    table = np.genfromtxt(DATA / f"trajectory-{name}.csv", delimiter=",", names=True)
    q = np.stack([table[f"q_link_{i}_rad"] if i <= 3 else table[f"q_motor_{i}_rad"] for i in range(1, 7)], axis=1)
    torque = np.stack([table[f"torque_motor_abs_{i}_Nm"] for i in range(1, 7)], axis=1)
    return table["t_s"], q + DATA_TO_DH, torque


def published_counterbalance(q2):
    """The source's law (kr300-model.yaml counterbalance_axis2), restated: load relief [Nm]."""
    c = MODEL["counterbalance_axis2"]["constants"]
    delta = q2 + np.radians(c["delta0_deg"])
    D, k = c["D"], c["k"]
    s = np.sqrt(D**2 + k**2 - 2 * D * k * np.cos(delta)) - (D - k)
    h = D * k * np.sin(delta) / (s + D - k)
    area = np.pi * (c["d_piston"] ** 2 - c["d_rod"] ** 2) / 4
    p = c["Z"] * c["R_s"] * c["T"] * c["m_gas"] / (c["V_gas"] - s * area)
    return h * p * area, p


def published_friction(qd):
    """The identified joint-side friction law of the source (kr300-model.yaml friction.mat_law)."""
    s = {k: np.array(v) for k, v in MODEL["friction"]["mat_law"]["sets"]["identified"].items()}
    return s["f_asym"] + s["f_vis"] * qd + s["f_coul"] * np.tanh(s["s_f"] * qd) + s["f_a"] * np.tanh(s["f_b"] * qd)


def test_home_pose_and_holding_torques(kr300):
    # README "Angle conventions": the flange at (1.59, 0, 1.784) m, tool frame = world frame.
    pose = kr300.fk(HOME)
    assert pose.position == pytest.approx([1.59, 0, 1.784], abs=1e-12)
    assert np.allclose(pose.rotation, np.eye(3), atol=1e-12)
    # README table "holding torque, motor side": gravity + counterbalance with 151.2 kg.
    assert kr300.dynamics.motor_holding_torque(HOME) == pytest.approx([0, -8.30, -11.31, -0.11, -2.26, 0], abs=0.006)


def test_gas_counterbalance_is_the_published_law(kr300):
    dyn = kr300.dynamics
    relief, pressure = published_counterbalance(np.radians(-90))
    assert relief == pytest.approx(631.7, abs=0.05) and pressure / 1e5 == pytest.approx(163.1, abs=0.05)
    for q2 in np.radians(np.linspace(-140, -5, 28)):
        q = HOME.copy()
        q[1] = q2
        # servoarm's balancer torque acts on the joint; the source's tau_cb is a load (the opposite sign)
        assert dyn.balancer_torque(q)[1] == pytest.approx(-published_counterbalance(q2)[0], rel=1e-10, abs=1e-7)
    # Without it the axis-2 holding torque at home is the bare gravity load: README, -2850 Nm.
    assert (dyn.holding_torque(HOME) + dyn.balancer_torque(HOME))[1] == pytest.approx(-2850, abs=1)


def test_drive_torques_include_the_friction_offset_and_second_tanh(kr300):
    dyn = kr300.dynamics
    G = dyn.drive.gear_ratio

    def friction(qd):  # the drive torque less the joint torque through the gear, at zero acceleration
        return dyn.motor_torque(HOME, qd, np.zeros(6)) - dyn.inverse_dynamics(HOME, qd, np.zeros(6)) / G

    at_rest = dyn.motor_torque(HOME, np.zeros(6), np.zeros(6)) - dyn.motor_holding_torque(HOME)
    assert at_rest == pytest.approx(published_friction(np.zeros(6)) / G, rel=1e-9)  # f_asym / G
    assert np.abs(at_rest).min() > 1e-3
    for speed in (2e-5, 1e-4, -3e-4, 0.05, -0.4):  # joint side [rad/s]: across the sharp second step
        qd = np.full(6, speed)
        assert friction(qd) == pytest.approx(published_friction(qd) / G, rel=1e-9, abs=1e-12)
    # Axis 2 half way up its second step: f_asym + f_a / 2 + f_vis qd + f_coul tanh(qd), over G.
    qd = np.zeros(6)
    qd[1] = np.arctanh(0.5) / 47299.33221584944
    assert friction(qd)[1] == pytest.approx(
        (-16.60150924209389 + 0.5 * 420.6960488127307 + 1729.851974049744 * qd[1] + 117.46495708887339 * np.tanh(qd[1]))
        / G[1],
        rel=1e-9,
    )


@pytest.mark.parametrize("name", ["A", "B"])
def test_predicted_motor_torque_matches_the_published_baseline(kr300, name):
    t, q, measured = recording(name)
    qd, qdd = savgol_derivatives(np.arange(len(t)) * 0.004, q, [41, 41, 41, 11, 11, 11])  # t_s is single precision
    bundled = motor_torque_along(kr300, q, qd, qdd)
    published = kr300.dynamics.payload
    point_mass = motor_torque_along(
        kr300.with_payload(BodyInertia.point_mass(published.mass, published.com)), q, qd, qdd
    )  # the source's point mass
    moving = (t >= 1.8) & (t <= 8.2)  # on the file's t_s, as the README's baseline
    for window, rows in (("moving", moving), ("full", slice(None))):
        rmse, r2 = BASELINE[(name, window)]
        fit = fit_errors(point_mass[rows], measured[rows])
        assert fit["rmse"] == pytest.approx(rmse, abs=0.0015), window  # the README prints 3 decimals
        assert fit["r2"] == pytest.approx(r2, abs=0.0015), window
        # The bundled file's estimated payload inertia changes the fit only a little.
        ours = fit_errors(bundled[rows], measured[rows])
        assert np.all(np.abs(ours["rmse"] - fit["rmse"]) < 0.015), ours["rmse"]
        assert np.all(ours["r2"] > np.array(r2) - 0.005), ours["r2"]
