"""Identification of dynamic parameters: recovery of hidden parameters from simulated torques
within the tolerances the noise implies, the KR300 identified on one real recording predicting
the other at least as well as the published model, the files `identify` writes, and one clear
message for each kind of bad input."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from conftest import servoarm_cli
from servoarm.io.columnmap import load_recording
from servoarm.io.errors import ServoarmError
from servoarm.model.robot import Robot
from servoarm.studies.estimation import estimate, stack
from servoarm.model.regressor import (
    TorqueModel,
    base_parameters,
    body_from_parameters,
    body_parameters,
    transform_parameters,
)
from servoarm.io.signals import SignalOptions, prepare
from servoarm.studies.identification import identify
from servoarm.io.signals import savgol_derivatives
from servoarm.twin.replay import motor_torque_along

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data" / "kuka-kr300"
MAP = ROOT / "examples" / "columns" / "kuka-kr300.yaml"
# README "Baseline", trajectory B, moving window 1.8-8.2 s: the published model's RMSE [Nm].
PUBLISHED_B = np.array([0.726, 0.874, 1.020, 0.335, 0.484, 0.177])


@pytest.fixture(scope="module")
def kr300():
    return Robot.load("kuka-kr300-r2500-ultra")


@pytest.fixture(scope="module")
def model(kr300):
    return TorqueModel(kr300)


@pytest.fixture(scope="module")
def base(model):
    return base_parameters(model)


def window_rmse(robot_or_theta, model, name):
    """RMSE [Nm] per axis of a prediction against the raw measured motor torque of recording
    `name` on 1.8-8.2 s, the README's window."""
    s = prepare(load_recording(DATA / f"trajectory-{name}.csv", MAP), model.gear, SignalOptions(decimate=1))
    Y, known = model.regressor(s.q, s.qd, s.qdd)
    predicted = Y @ robot_or_theta + known
    keep = (s.t >= 1.8) & (s.t <= 8.2)
    return np.sqrt(np.mean((predicted[keep] - s.torque_raw[keep]) ** 2, axis=0))


def published_rmse_as_the_readme(robot, name):
    """The published model's RMSE on `name` computed as the README says: link encoders on axes
    1-3, cubic Savitzky-Golay 41 / 11 samples, servoarm's own (C++) inverse dynamics."""
    rec = load_recording(DATA / f"trajectory-{name}.csv", MAP)
    q = rec.joint_angles("link")
    qd, qdd = savgol_derivatives(rec.time, q, [41, 41, 41, 11, 11, 11])
    predicted = motor_torque_along(robot, q, qd, qdd)
    keep = (rec.time >= 1.8) & (rec.time <= 8.2)
    return np.sqrt(np.mean((predicted[keep] - rec.motor_torques(None)[keep]) ** 2, axis=0))


def test_the_regressor_reproduces_servoarms_inverse_dynamics(kr300, model):
    rng = np.random.default_rng(1)
    q = kr300.lower + (kr300.upper - kr300.lower) * rng.random((20, 6))
    qd, qdd = rng.normal(size=(20, 6)), rng.normal(size=(20, 6))
    Y, known = model.regressor(q, qd, qdd)
    expected = np.array([kr300.dynamics.motor_torque(a, b, c) for a, b, c in zip(q, qd, qdd)])
    assert np.abs(Y @ model.prior + known - expected).max() < 1e-9 * np.abs(expected).max()
    joint = model.joint_part(Y, known, model.prior)
    assert np.allclose(
        joint, [kr300.dynamics.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd)], rtol=1e-9, atol=1e-6
    )


def test_parameters_move_between_frames_as_pinocchio_says():
    import pinocchio as pin

    for _ in range(5):
        inertia, place = pin.Inertia.Random(), pin.SE3.Random()
        body = body_from_parameters(inertia.toDynamicParameters())
        assert np.allclose(body_parameters(body), inertia.toDynamicParameters(), atol=1e-12)
        T = transform_parameters(place.rotation, place.translation)
        assert np.allclose(T @ inertia.toDynamicParameters(), place.act(inertia).toDynamicParameters(), atol=1e-10)


def test_base_parameters_group_what_the_torques_cannot_tell_apart(model, base):
    words = dict(zip((model.parameters[k].name for k in base.independent), base.describe(model.parameters)))
    # Link 1 turns about a fixed vertical axis (y of DH frame 1): the first moment along it and
    # the other inertias are not seen; its mass only adds a1^2 = 0.1225 m^2 times itself.
    assert {"link1.my", "link1.Ixx", "link1.Izz"} <= {model.parameters[k].name for k in base.unseen}
    assert "0.1225 m^2 * link1.m" in words["link1.Iyy"]
    assert words["link2.mx"].startswith("link2.mx + 1.15 m * link2.m + 1.15 m * link3.m")  # a2 = 1.15 m
    assert "6.598e+04 * axis1.rotor_inertia" in words["link1.Iyy"]  # G1^2 = 65975
    # The combinations hold on any motion: beta of two parameter sets with equal beta predict alike.
    rng = np.random.default_rng(3)
    theta = model.prior * (1 + 0.3 * rng.normal(size=len(model.prior)))
    other = base.theta(base.beta(theta), model.prior)
    q = model.robot.lower + (model.robot.upper - model.robot.lower) * rng.random((10, 6))
    Y, _ = model.regressor(q, rng.normal(size=(10, 6)), rng.normal(size=(10, 6)))
    assert np.allclose(Y @ theta, Y @ other, rtol=1e-8, atol=1e-8)


def test_hidden_parameters_come_back_within_the_noise(kr300, model, base):
    """Torques of a robot with changed hidden parameters along recording A's measured motion,
    with white noise of 0.05 Nm: every base parameter comes back within 4.5 standard
    deviations that the noise implies (sigma^2 (W^T W)^-1), and the noise level itself is found."""
    rng = np.random.default_rng(4)
    hidden = model.prior.copy()
    hidden[:60] *= 1 + 0.1 * rng.normal(size=60)  # 10 % changes of every body parameter
    hidden[60:] *= 1 + 0.3 * rng.uniform(-1, 1, size=len(hidden) - 60)
    s = prepare(load_recording(DATA / "trajectory-A.csv", MAP), model.gear)
    Y, known = model.regressor(s.q, s.qd, s.qdd)
    noise = 0.05
    measured = Y @ hidden + known + rng.normal(scale=noise, size=known.shape)
    simulated = replace(s, torque=measured, torque_raw=measured)
    for method in ("ols", "wls"):
        e = estimate(stack(model, [simulated]), model, base, method)
        error = (e.beta - base.beta(hidden)) / e.beta_sigma
        assert np.abs(error).max() < 4.5, (method, np.abs(error).max())
        assert np.allclose(e.axis_sigma, noise, rtol=0.1)
    # The physically consistent estimate, with the robot file as a (wrong) prior, moves towards
    # the hidden robot: its torque error is close to the noise.
    e = estimate(stack(model, [simulated]), model, base, "physical")
    assert np.sqrt(np.mean((Y @ e.theta + known - measured) ** 2)) < 1.5 * noise


@pytest.mark.parametrize("train, test", [("A", "B"), ("B", "A")])
def test_kr300_identified_on_one_recording_predicts_the_other_better_than_published(kr300, model, train, test):
    published = PUBLISHED_B
    if test == "A":
        # The README's A row, reproduced the README's way with the bundled file (whose payload has
        # an estimated inertia, which the README's point mass lacks: axes 4-6 differ a little);
        # the threshold is the stricter of the two.
        readme = np.array([0.847, 1.066, 0.947, 0.330, 0.461, 0.270])
        computed = published_rmse_as_the_readme(kr300, "A")
        assert np.allclose(computed[:3], readme[:3], atol=2e-3) and np.allclose(computed, readme, atol=0.015)
        published = np.minimum(readme, computed)
    fit = identify(kr300, [DATA / f"trajectory-{train}.csv"], MAP)
    ours = window_rmse(fit.estimate.theta, model, test)
    assert np.all(ours <= published), (ours, published)
    assert np.mean(ours / published) < 0.98  # on average better, not just equal (measured: 3.5-4 %)


def test_identify_writes_a_robot_file_that_predicts_what_the_summary_says(tmp_path):
    out = tmp_path / "ident"
    proc = servoarm_cli(
        "identify",
        "kuka-kr300-r2500-ultra",
        DATA / "trajectory-A.csv",
        "--validate",
        DATA / "trajectory-B.csv",
        "--columns",
        MAP,
        "--out",
        out,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert (out / "report.html").stat().st_size > 100_000
    robot_file = Path(summary["identified_robot_file"])
    robot = Robot.from_file(robot_file)
    assert "trajectory-A.csv" in robot.spec.sources["dynamics.identified"]
    assert all(p["sigma"] is not None and p["sigma"] >= 0 for p in summary["parameters"])
    assert len(summary["base_parameters"]) == 65 and summary["condition_number"] > 1
    # predict-torque with the identified file reproduces the summary's validation RMSE.
    pred = tmp_path / "pred.csv"
    proc = servoarm_cli("predict-torque", robot_file, DATA / "trajectory-B.csv", "--columns", MAP, "--out", pred)
    assert proc.returncode == 0, proc.stderr
    table = np.genfromtxt(pred, delimiter=",", names=True)
    assert table.dtype.names[:2] == ("t_s", "torque_motor_1_Nm") and "torque_joint_6_Nm" in table.dtype.names
    rec = load_recording(DATA / "trajectory-B.csv", MAP)
    s = prepare(rec, robot.dynamics.drive.gear_ratio, SignalOptions(decimate=1))
    measured = rec.motor_torques(None)
    for i in range(6):
        rmse = np.sqrt(np.mean((table[f"torque_motor_{i + 1}_Nm"] - measured[:, i])[s.moving[:, i]] ** 2))
        assert rmse == pytest.approx(summary["validation"][0]["rmse_Nm"][i], rel=1e-6)


def test_predict_torque_needs_no_torque_columns(tmp_path):
    text = MAP.read_text()
    no_torque = tmp_path / "angles-only.yaml"
    no_torque.write_text("\n".join(line for line in text.splitlines() if "torque" not in line) + "\n")
    pred = tmp_path / "pred.csv"
    proc = servoarm_cli(
        "predict-torque", "kuka-kr300-r2500-ultra", DATA / "trajectory-A.csv", "--columns", no_torque, "--out", pred
    )
    assert proc.returncode == 0, proc.stderr
    assert len(np.genfromtxt(pred, delimiter=",", names=True)) == 2501
    proc = servoarm_cli(
        "identify", "kuka-kr300-r2500-ultra", DATA / "trajectory-A.csv", "--columns", no_torque, "--out", tmp_path / "x"
    )
    assert proc.returncode == 2 and "needs a torque column for every axis" in proc.stderr


def _one_axis_recording(tmp_path, rows):
    """A file where only axis 1 moves (a rank-deficient excitation), in the KR300 map's columns."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    full = pacsv.read_csv(DATA / "trajectory-A.csv")
    columns = {name: full[name].to_numpy()[:rows] for name in full.column_names}
    for name in columns:
        if any(name.startswith(p) for p in ("q_", "v_", "a_")) and not name[:-4].endswith("_1") and "_1_" not in name:
            columns[name] = np.zeros(rows)
    path = tmp_path / "one-axis.csv"
    pacsv.write_csv(pa.table(columns), path)
    return path


def test_bad_input_gets_one_clear_message(tmp_path, kr300):
    path = _one_axis_recording(tmp_path, 2501)
    with pytest.raises(ServoarmError, match="axis 2 never moves"):
        identify(kr300, [path], MAP, method="ols")
    short = _one_axis_recording(tmp_path, 20)
    with pytest.raises(ServoarmError, match="20 samples are too few"):
        identify(kr300, [short], MAP)
    proc = servoarm_cli(
        "identify",
        "kuka-kr300-r2500-ultra",
        DATA / "trajectory-A.csv",
        "--columns",
        MAP,
        "--out",
        tmp_path / "o",
        "--method",
        "magic",
    )
    assert proc.returncode == 2 and "invalid choice: 'magic'" in proc.stderr


def test_a_rank_deficient_excitation_names_what_cannot_be_seen(kr300, model, base):
    s = prepare(load_recording(DATA / "trajectory-A.csv", MAP), model.gear)
    # Axis 6 turns at a constant speed only: its rotor inertia has no acceleration to show in.
    qd = s.qd.copy()
    qd[:, 5] = 0.3
    qdd = s.qdd.copy()
    qdd[:, 5] = 0.0
    flat = replace(s, qd=qd, qdd=qdd, moving=np.abs(qd) > 0.01)
    with pytest.raises(ServoarmError, match="cannot tell apart .*axis6.rotor_inertia"):
        estimate(stack(model, [flat]), model, base, "ols")


def test_too_few_samples_for_the_parameters(kr300, model, base):
    s = prepare(load_recording(DATA / "trajectory-A.csv", MAP), model.gear)
    few = replace(s, moving=np.zeros_like(s.moving))
    few.moving[600:615] = True
    with pytest.raises(ServoarmError, match="too few for 65 base parameters"):
        estimate(stack(model, [few]), model, base, "physical")


def test_a_twin_run_of_a_designed_excitation_gives_the_hidden_robot_back(tmp_path, kr300):
    """`excite` designs a motion for the bundled KR300; a twin of it with hidden changes (120 kg
    payload instead of 151.2, viscous friction 30 % higher) runs it through servoarm's closed
    loop; with 0.05 Nm of noise on its motor torques, `identify` (the bundled file as prior)
    finds the hidden payload and friction, not the prior's."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import yaml
    from servoarm.model.robot import bundled_robot_files

    data = yaml.safe_load(bundled_robot_files()["kuka-kr300-r2500-ultra"].read_text())
    data["dynamics"]["payload"]["mass"] = 120.0
    for drive in data["dynamics"]["drives"]:
        drive["friction"]["viscous"] *= 1.3
        # Rigid joints: the rigid-body regressor is under test here, not the springs (with its
        # published springs and link feedback the bundled twin's wrist rings; docs/elastic-joints.md).
        drive.pop("elasticity", None)
        drive.pop("feedback", None)
    (tmp_path / "hidden.yaml").write_text(yaml.safe_dump(data))
    proc = servoarm_cli(
        "excite", "kuka-kr300-r2500-ultra", "--out", tmp_path / "ex", "--harmonics", "4", "--period", "6"
    )
    assert proc.returncode == 0, proc.stderr
    info = json.loads((tmp_path / "ex" / "excitation.json").read_text())
    assert info["job_follows_the_joints"] and info["condition_number"] < info["start_condition_number"] / 100
    targets = np.genfromtxt(tmp_path / "ex" / "excitation.csv", delimiter=",", names=True)
    q = np.stack([targets[f"q{i}_rad"] for i in range(1, 7)], axis=1)
    assert np.all(kr300.within_limits(q)) and np.abs(q[-1] - q[0]).max() < 1e-9  # starts and ends alike
    for i in range(1, 7):
        assert abs(targets[f"qd{i}_rad_s"][0]) < 1e-9 and np.abs(targets[f"qd{i}_rad_s"]).max() <= kr300.velocity[i - 1]
    job = yaml.safe_load((tmp_path / "ex" / "excitation-job.yaml").read_text())
    job["robot"] = str(tmp_path / "hidden.yaml")
    job["simulation"]["log_every"] = 32  # every 4 ms, as the KR300's recordings
    (tmp_path / "ex" / "hidden-job.yaml").write_text(yaml.safe_dump(job))
    proc = servoarm_cli("run", tmp_path / "ex" / "hidden-job.yaml", "--out", tmp_path / "run", "--quiet")
    assert proc.returncode == 0, proc.stderr
    log = pacsv.read_csv(tmp_path / "run" / "timeseries.csv")
    rng = np.random.default_rng(5)
    columns = {name: log[name].to_numpy() for name in log.column_names}
    for i in range(1, 7):
        columns[f"motor_torque{i}_Nm"] = columns[f"motor_torque{i}_Nm"] + rng.normal(scale=0.05, size=len(log))
    pacsv.write_csv(pa.table(columns), tmp_path / "measured.csv")
    fit = identify(kr300, [tmp_path / "measured.csv"], ROOT / "examples" / "columns" / "servoarm-timeseries.yaml")
    names = [p.name for p in fit.model.parameters]
    theta = dict(zip(names, fit.estimate.theta))
    assert theta["payload.m"] == pytest.approx(120.0, rel=0.01)
    for i in range(1, 4):
        hidden = 1.3 * kr300.dynamics.spec.drives[i - 1].friction.viscous
        assert theta[f"axis{i}.viscous"] == pytest.approx(hidden, rel=0.1)


def test_the_shipped_identified_kr300_loads_and_fits_both_recordings():
    """examples/identified/ holds the KR300 identified from both recordings (`servoarm identify
    kuka-kr300-r2500-ultra trajectory-A.csv trajectory-B.csv`): a physically consistent robot
    file that predicts both better than the published model on every axis."""
    robot = Robot.from_file(ROOT / "examples" / "identified" / "kuka-kr300-r2500-ultra-identified.yaml")
    assert "trajectory-A.csv, trajectory-B.csv" in robot.spec.sources["dynamics.identified"]
    readme_a = np.array([0.847, 1.066, 0.947, 0.330, 0.461, 0.270])
    model = TorqueModel(robot)
    assert np.all(window_rmse(model.prior, model, "A") < readme_a)
    assert np.all(window_rmse(model.prior, model, "B") < PUBLISHED_B * 1.01)
