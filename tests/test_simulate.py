"""The drive cascade and the closed-loop simulator: Table 2, the tuning rules' step responses,
following errors, integrator accuracy, holding, saturation and divergence."""

import json

import numpy as np
import pytest

from servoarm import _core
from servoarm.drives import axis
from servoarm.cli.main import main
from servoarm.io.errors import ServoarmError
from servoarm.drives.simulate import SimulationDiverged, SimulationOptions, simulate
from servoarm.drives.tuning import tune_axis, tune_robot
from servoarm.model.dynamics import SampleTimes

TIMES = SampleTimes()  # Table 1: 125 us, 125 us, 4 ms
J1 = 7.8e-3  # Table 2's axis-1 inertia at the motor shaft


def printed(value, digits):
    """The value as Table 2 prints it, to `digits` significant digits."""
    return float(f"{value:.{digits - 1}e}")


def test_paper_preset_reproduces_table_2(nj130):
    a = tune_robot(nj130, "paper")[0]
    table2 = {
        "T_Ei": (3.6e-4, 2),
        "T_En": (0.0012, 2),
        "T_N": (6.1e-4, 2),
        "K_P": (6.3934, 5),
        "T_n": (0.0024, 2),
        "T_Gn": (0.0024, 2),
        "T_x": (0.0096, 2),
        "K_v": (0.5210, 4),
    }
    for name, (value, digits) in table2.items():
        assert printed(getattr(a, name), digits) == value, name
    assert any("52.08" in note for note in a.notes)  # formula 1 against the table's K_v
    assert any("T_x" in note for note in a.notes)
    assert all(a.rules[name] for name in table2)


def test_consistent_preset_follows_the_rules():
    a = tune_axis(J1, TIMES, "consistent")
    T_N = 3 * 125e-6 + 2 * 125e-6
    assert a.T_N == pytest.approx(T_N) and a.K_P == pytest.approx(J1 / (2 * T_N))
    assert a.T_n == pytest.approx(4 * T_N) and a.T_Gn == a.T_n and a.T_En == pytest.approx(4 * T_N)
    assert a.K_v == pytest.approx(1 / (2 * (4 * T_N + 1.5 * 4e-3)))  # D = 1/sqrt(2): formula 1
    m = tune_axis(J1, TIMES, "consistent", speed_rule="magnitude")
    assert m.T_n is None and m.T_Gn == 0 and m.T_En == pytest.approx(2 * m.T_N, rel=1e-12)


def test_tune_cli_json(capsys):
    assert main(["tune", "comau-nj130", "--preset", "paper", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["axes"]) == 6
    assert set(data["axes"][0]) >= {"T_Ei", "T_En", "T_N", "K_P", "T_n", "T_Gn", "T_x", "K_v"}
    assert main(["tune", "comau-nj130", "--damping", "-1"]) == 2


def test_speed_loop_by_the_symmetrical_optimum():
    # Continuous theory: 43.4 % overshoot without the setpoint filter, 8.1 % with it. The discrete
    # loop (one-sample delays, speed from angle differences) gives a little less with the filter
    # (5-6 %: the filter is discretised exactly, the delays are shorter than their PT1 models).
    a = tune_axis(J1, TIMES, "consistent")
    without = axis.speed_step(a, J1, TIMES, with_filter=False).metrics.overshoot
    with_ = axis.speed_step(a, J1, TIMES, with_filter=True).metrics.overshoot
    assert 0.38 < without < 0.48
    assert 0.04 < with_ < 0.09


def test_position_loop_at_damping_0707():
    a = tune_axis(J1, TIMES, "consistent", damping=1 / np.sqrt(2))
    # The lumped model K_v / (s (1 + s T_x)) with D = 0.707 overshoots 4.3 % ...
    t = np.linspace(0, 0.3, 30001)
    from scipy.signal import lti, step

    _, y = step(lti([a.K_v], [a.T_x, 1, a.K_v]), T=t)
    assert y.max() - 1 == pytest.approx(0.0432, abs=0.001)
    # ... and so does the discrete cascade, whose lag T_x = T_En + 1.5 T_Ax lumps (a little
    # less: the speed loop's equivalent 4 T_N is generous for a loop that reaches its setpoint
    # in about 7 T_N).
    m = axis.position_step(a, J1, TIMES).metrics
    assert 0.02 < m.overshoot < 0.05 and m.settling_time < 0.1
    f = axis.frequency_response(a, J1, TIMES)
    assert 60 < f.position_phase_margin < 75 and 30 < f.speed_phase_margin < 40  # SO: 36.9 deg without delays


def test_following_error_at_constant_speed():
    a = tune_axis(J1, TIMES, "consistent")
    plain = axis.ramp_following_error(a, J1, TIMES, speed=1.0)
    assert plain.y[-1] == pytest.approx(1.0 / a.K_v, rel=1e-6)  # v / K_v
    fed = axis.ramp_following_error(a, J1, TIMES, speed=1.0, velocity_feedforward=1.0)
    assert np.abs(fed.y[fed.t > 0.1]).max() < 1e-4 * plain.y[-1]  # nearly vanishes


def _smooth_move(robot, seconds=2.5, total=3.0):
    T = robot.dynamics.sample_times.position
    t = np.arange(int(round(total / T)) + 1) * T
    q0 = np.array([0.2, 0.3, -0.2, 0.1, -0.5, 0.3])
    dq = np.array([0.8, -0.4, 0.5, 1.0, 0.7, -1.2])
    x = np.clip(t / seconds, 0, 1)
    s = 0.5 - 0.5 * np.cos(np.pi * x)
    sd = 0.5 * np.pi / seconds * np.sin(np.pi * x)
    sdd = 0.5 * (np.pi / seconds) ** 2 * np.cos(np.pi * x) * (t < seconds)
    return q0 + s[:, None] * dq, sd[:, None] * dq, sdd[:, None] * dq


def test_integrator_error_is_below_a_micrometre_at_the_tcp(nj130):
    q, v, _ = _smooth_move(nj130)
    opts = dict(velocity_feedforward=1.0)
    run = simulate(nj130, None, q, v_targets=v, options=SimulationOptions(**opts))
    finer = simulate(nj130, None, q, v_targets=v, options=SimulationOptions(substeps=10, **opts))
    gap = np.linalg.norm(nj130.fk_batch(run.q)[:, :3, 3] - nj130.fk_batch(finer.q)[:, :3, 3], axis=1)
    assert gap.max() < 1e-6
    assert np.abs(run.q[-1] - q[-1]).max() < 1e-3  # and it did follow the move


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_holding_settles_to_the_holding_torques(nj130, integrator):
    q0 = np.array([0.2, 0.3, -0.2, 0.1, -0.5, 0.3])
    res = simulate(
        nj130, None, np.tile(q0, (500, 1)), options=SimulationOptions(start_from_holding=False, integrator=integrator)
    )
    hold = nj130.dynamics.motor_holding_torque(q0)
    assert np.abs(res.motor_torque[-1] - hold).max() < 1e-6  # Nm
    assert np.abs(res.following_error[-1]).max() < 1e-9
    assert np.abs(res.following_error).max() > 1e-4  # starting from zero torque, the robot first sagged


def _quintic_move(robot, seconds=1.0, total=1.3):
    """A rest-to-rest move with continuous acceleration (quintic), targets at T_Ax."""
    T = robot.dynamics.sample_times.position
    t = np.arange(int(round(total / T)) + 1) * T
    x = np.clip(t / seconds, 0, 1)
    dq = np.array([0.8, -0.4, 0.5, 1.0, 0.7, -1.2])
    s, sd = 10 * x**3 - 15 * x**4 + 6 * x**5, (30 * x**2 - 60 * x**3 + 30 * x**4) / seconds
    sdd = (60 * x - 180 * x**2 + 120 * x**3) / seconds**2 * (t < seconds)
    q0 = np.array([0.2, 0.3, -0.2, 0.1, -0.5, 0.3])
    return q0 + s[:, None] * dq, sd[:, None] * dq, sdd[:, None] * dq


def test_feedforward_tracks_a_fast_move(nj130):
    q, v, a = _quintic_move(nj130)
    errors = {}
    for name, kw in (
        ("none", {}),
        ("speed", dict(velocity_feedforward=1.0)),
        ("speed+torque", dict(velocity_feedforward=1.0, torque_feedforward=1.0, fine_interpolation=True)),
    ):
        res = simulate(nj130, None, q, v_targets=v, a_targets=a, options=SimulationOptions(**kw))
        errors[name] = np.abs(res.following_error).max()
    # Without feedforward the axes lag by v / K_v (tens of mrad); the speed feedforward takes
    # that away, the torque feedforward (with the speed setpoint interpolated) half of the rest.
    assert errors["speed"] < 1e-3 * errors["none"]
    assert errors["speed+torque"] < 0.7 * errors["speed"]


def test_explicit_current_loop_behaves_like_its_equivalent(nj130):
    q, v, _ = _smooth_move(nj130, seconds=1.0, total=1.5)
    eq = simulate(nj130, None, q, v_targets=v, options=SimulationOptions(velocity_feedforward=1.0))
    ex = simulate(
        nj130, None, q, v_targets=v, options=SimulationOptions(velocity_feedforward=1.0, current_model="explicit")
    )
    # The explicit loop, tuned by the magnitude optimum, is about as fast as the 2 T_si lag
    # that stands for it: the joints move alike to a few microradians.
    assert np.abs(ex.q - eq.q).max() < 2e-5
    assert not np.any(ex.saturation & _core.VOLTAGE_LIMIT)


def test_limits_are_flagged(nj130):
    q0 = np.zeros(6)
    far = np.tile(q0, (100, 1))
    far[1:, 0] = 1.0  # a 1 rad step on axis 1
    res = simulate(nj130, None, far)
    assert np.any(res.saturation[:, 0] & _core.TORQUE_LIMIT)
    assert np.any(res.saturation[:, 0] & _core.SPEED_LIMIT)  # K_v * 1 rad * G1 is far above 428 rad/s
    assert np.abs(res.speed_ref[:, 0]).max() <= nj130.dynamics.drive.max_speed[0]
    assert np.abs(res.motor_torque[:, 0]).max() <= nj130.dynamics.drive.max_torque[0] + 1e-9


def test_feedforward_needs_its_targets(nj130):
    q = np.zeros((5, 6))
    with pytest.raises(ServoarmError, match="velocity_feedforward needs v_targets"):
        simulate(nj130, None, q, SimulationOptions(velocity_feedforward=1.0))
    with pytest.raises(ServoarmError, match="torque_feedforward needs v_targets and a_targets"):
        simulate(nj130, None, q, SimulationOptions(torque_feedforward=1.0), v_targets=q)
    with pytest.raises(ServoarmError, match="outside its range"):
        simulate(nj130, None, np.full((5, 6), 3.0))
    with pytest.raises(ServoarmError, match=r"shape \(2, 5, 6\) is not \(N, 6\)"):
        simulate(nj130, None, np.zeros((2, 5, 6)))
    with pytest.raises(ServoarmError, match="log less often"):
        simulate(nj130, None, q, SimulationOptions(settle_time=1e6))
    with pytest.raises(ServoarmError, match="six AxisTuning"):
        simulate(nj130, [1] * 6, q)


def test_too_stiff_friction_is_refused():
    import yaml
    from servoarm.model.robot import Robot, bundled_robot_files
    from servoarm.model.robotfile import parse_robot_spec

    spec = yaml.safe_load(open(bundled_robot_files()["comau-nj130"]).read())
    spec["dynamics"]["drives"][5]["friction"]["smoothing_speed"] = 1e-4
    robot = Robot(parse_robot_spec(yaml.safe_dump(spec), "stiff"))
    with pytest.raises(ServoarmError, match="axis 6: the gear friction is too stiff .* or substeps >= "):
        simulate(robot, None, np.zeros((5, 6)))


def test_divergence_stops_the_run_and_keeps_the_log():
    # A speed controller of the wrong sign on axes without torque limits: the speed runs away.
    robot = axis.rigid_axes(J1, TIMES)
    bad = [tune_axis(J1, TIMES, "consistent")] * 6
    bad = [a.__class__(**{**a.to_dict(), "K_P": -a.K_P}) for a in bad]
    q = np.tile(np.zeros(6), (200, 1))
    q[1:, 0] = 0.01
    with pytest.raises(SimulationDiverged) as info:
        simulate(robot, bad, q)
    assert "diverged at t = " in str(info.value) and "on axis" in str(info.value)
    partial = info.value.result
    assert 0 < len(partial.t) < 200 * 32 and np.all(np.isfinite(partial.q))


def test_bad_options_are_refused(nj130):
    q = np.zeros((3, 6))
    with pytest.raises(ServoarmError, match="integrator 'leapfrog' is unknown"):
        simulate(nj130, None, q, options=SimulationOptions(integrator="leapfrog"))
    with pytest.raises(ServoarmError, match="substeps = 0"):
        simulate(nj130, None, q, options=SimulationOptions(substeps=0))
    with pytest.raises(ServoarmError, match="has no 'dynamics' block"):
        simulate(__import__("servoarm.model.robot").model.robot.Robot.load("abb-irb2400"), None, q)


def test_runs_are_bit_identical(nj130):
    q, v, a = _quintic_move(nj130, seconds=0.5, total=0.6)
    opts = SimulationOptions(velocity_feedforward=1.0, torque_feedforward=1.0)
    first = simulate(nj130, None, q, opts, v_targets=v, a_targets=a)
    second = simulate(nj130, None, q, opts, v_targets=v, a_targets=a)
    for name in ("q", "v", "a", "motor_torque", "current", "torque_command"):
        assert np.array_equal(getattr(first, name), getattr(second, name)), name


def test_threads_on_one_robot_with_different_payloads_give_the_serial_results(nj130):
    """Each run has a workspace of its own: runs of one robot (its model shared) with three
    payloads, six at once in threads, give the serial runs' logs bit for bit."""
    from concurrent.futures import ThreadPoolExecutor

    from servoarm.model.dynamics import BodyInertia

    q, v, a = _quintic_move(nj130, seconds=0.3, total=0.4)
    opts = SimulationOptions(velocity_feedforward=1.0, torque_feedforward=1.0)
    tuning = tune_robot(nj130, "consistent")
    robots = [
        nj130.with_payload(None if mass == 0 else BodyInertia.point_mass(mass, nj130.tool[:3, 3]))
        for mass in (0.0, 60.0, 130.0)
    ]
    assert all(r.dynamics.model is nj130.dynamics.model for r in robots)

    def run(robot):
        return simulate(robot, tuning, q, opts, v_targets=v, a_targets=a)

    serial = [run(r) for r in robots]
    # The payloads matter: 130 kg more at the TCP bends axis 2's following error by more than 1e-6 rad.
    assert np.abs(serial[2].following_error[:, 1] - serial[0].following_error[:, 1]).max() > 1e-6
    with ThreadPoolExecutor(max_workers=6) as pool:
        parallel = list(pool.map(run, robots * 2))
    for k, result in enumerate(parallel):
        for name in ("q", "v", "a", "motor_torque", "current", "torque_command"):
            assert np.array_equal(getattr(result, name), getattr(serial[k % 3], name)), (k, name)
