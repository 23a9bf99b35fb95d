"""Kinematic calibration: recovery of known errors from synthetic measurements, generalisation
on the UR10 laser-tracker series (fit on one region or series, validate on poses not fitted),
the calibrated robot file, and one clear message for each kind of bad input."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import servoarm_cli

from servoarm.io.columnmap import load_recording
from servoarm.io.errors import ServoarmError
from servoarm.model.robot import Robot
from servoarm.studies.calibration import (
    CalibrationOptions,
    MeasuredPoses,
    calibrate,
    deflected_joints,
    error_stats,
    measured_poses,
    position_errors,
)
from servoarm.studies.calibration_output import calibrated_robot

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data" / "ur10-laser-tracker"
COLUMNS = ROOT / "examples" / "columns" / "ur10-laser-tracker.yaml"
SERIES_A, SERIES_B = DATA / "series_A_grid.csv", DATA / "series_B_joint_configurations.csv"
# The aim for poses not fitted, and the baseline's share that must at least be removed.
AIM_MM = 0.45


@pytest.fixture(scope="module")
def ur10():
    return Robot.load("ur10")


@pytest.fixture(scope="module")
def series_b():
    recording = load_recording(SERIES_B, COLUMNS)
    return measured_poses(recording), recording.poses["goal"].position


@pytest.fixture(scope="module")
def series_a():
    return measured_poses(load_recording(SERIES_A, COLUMNS))


def synthetic(robot, truth_dh, frame, target, n, noise, seed):
    """Measured positions of `n` random poses of a robot with DH rows `truth_dh`, seen from
    `frame` (4x4) with the target offset `target` (3,) [m], plus Gaussian noise [m]."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (n, 6))
    q[:, 1] = rng.uniform(-2.8, -0.3, n)  # arm above the base plane
    tool = np.eye(4)
    tool[:3, 3] = target
    from servoarm import _core

    t = _core.DHChain(truth_dh, frame, tool).tcp_batch(q)
    return MeasuredPoses("synthetic", q, t[:, :3, 3] + rng.normal(0, noise, (n, 3)))


def test_known_errors_are_recovered_and_unseen_parameters_named(ur10):
    rng = np.random.default_rng(1)
    truth = ur10.dh + rng.uniform(-1, 1, (6, 4)) * [5e-4, 5e-4, 1e-3, 1e-3]
    frame = np.eye(4)
    frame[:3, :3] = Rotation.from_rotvec([0.01, -0.02, 2.0]).as_matrix()
    frame[:3, 3] = [1.5, -2.0, 0.3]
    data = synthetic(ur10, truth, frame, [0.002, -0.001, 0.093], 400, 1e-5, 2)
    cal = calibrate(ur10, [data])
    before = error_stats(position_errors(cal.model, cal.nominal.x, 0))
    after = error_stats(position_errors(cal.model, cal.calibrated.x, 0))
    assert before["mean_mm"] > 0.3  # the errors matter
    assert after["rms_mm"] < 0.03  # noise of 0.01 mm per coordinate: RMS 0.017 mm
    fixed = cal.calibrated.fixed
    # Along the parallel axes 2-4 only d2 + d3 + d4 is seen; d1 and theta1 act like the frame.
    assert {"d1", "theta1", "d3", "d4"} <= set(fixed)
    assert "frame0.z" in fixed["d1"] and "not identifiable" in fixed["d1"]
    # Seen parameters come out near the truth, within a few sigma.
    for name in ("a2", "a3", "alpha2", "theta2"):
        i = cal.model.index(name)
        err = cal.calibrated.x[i] - (truth - ur10.dh).ravel()[i]
        assert abs(err) < 5 * cal.calibrated.sigma[i] + 1e-6, name
    assert np.isfinite(cal.calibrated.condition) and cal.calibrated.condition > 1


def test_region_split_of_series_b(ur10, series_b):
    """Fit on the poses with x >= 0 (base_link), validate on the other half of the workspace."""
    data, goal = series_b
    east = goal[:, 0] >= 0
    cal = calibrate(ur10, [data.subset(east)], CalibrationOptions(compliance=True))
    v = cal.validate(data.subset(~east))
    assert v["before"]["mean_mm"] > 0.9  # nominal UR DH, frames fitted: about 1.1 mm there
    assert v["after"]["mean_mm"] <= AIM_MM
    assert v["after"]["mean_mm"] < 0.5 * v["before"]["mean_mm"]
    # Gravity deflection: the base joints' stiffness comes out near 1e5 Nm/rad.
    c = cal.calibrated.x[cal.model.index("compliance2") : cal.model.index("compliance2") + 2]
    assert np.all((c > 2e-6) & (c < 3e-5))


def test_series_a_calibration_holds_on_series_b(ur10, series_a, series_b):
    """Another day, another tracker placement, another part of the workspace: fit on a third of
    series A, validate on all of series B with only B's tracker frame fitted."""
    rows = np.random.default_rng(0).random(series_a.n) < 0.25
    cal = calibrate(ur10, [series_a.subset(rows)], CalibrationOptions(compliance=True))
    v = cal.validate(series_b[0], refit_frame=True)
    assert v["before"]["mean_mm"] > 0.95
    assert v["after"]["mean_mm"] <= AIM_MM
    assert v["after"]["mean_mm"] < 0.5 * v["before"]["mean_mm"]


def test_calibrated_robot_file_gives_the_measured_point(ur10, series_b):
    data = series_b[0].subset(slice(0, 400))
    cal = calibrate(ur10, [data], CalibrationOptions(compliance=True))
    robot, text = calibrated_robot(cal, {"kinematics": "test"}, "ur10-test")
    assert "structure: ur" in text and robot.ik_method == "ur closed form refined by Newton"
    # FK of the file (with the gravity deflection of its elasticity block) is the model's
    # prediction; the fit took the torques of the nominal geometry, the file those of its own
    # (they differ by up to 0.2 Nm of 100 Nm: deflections by a few micrometres, a tenth of the
    # robot's repeatability).
    predicted = cal.model.predict(cal.calibrated.x, 0)[:, :3, 3]
    fk = robot.fk_batch(deflected_joints(robot, data.q))[:, :3, 3]
    assert np.abs(fk - predicted).max() < 5e-6
    rigid = calibrate(ur10, [data])
    rigid_robot, _ = calibrated_robot(rigid, {}, "ur10-rigid")
    assert (
        np.abs(rigid_robot.fk_batch(data.q)[:, :3, 3] - rigid.model.predict(rigid.calibrated.x, 0)[:, :3, 3]).max()
        < 1e-12
    )
    err = np.linalg.norm(fk - data.position, axis=1)
    assert err.mean() < 0.4e-3
    # Its IK recovers the measured joints from the poses the file predicts.
    q = deflected_joints(robot, data.q[:20])
    batch = robot.ik_batch(robot.fk_batch(q), q)
    assert np.min(np.abs(batch.q - q[:, None]).max(axis=2), axis=1).max() < 1e-9


def test_cli_writes_robot_summary_and_report(tmp_path):
    subset = tmp_path / "b.csv"
    with open(SERIES_B) as f:
        lines = f.readlines()
    subset.write_text("".join(lines[:301]))
    validation = tmp_path / "b-rest.csv"
    validation.write_text("".join([lines[0]] + lines[301:601]))
    out = tmp_path / "out"
    proc = servoarm_cli(
        "calibrate",
        "ur10",
        subset,
        "--columns",
        COLUMNS,
        "--out",
        out,
        "--validate",
        validation,
        "--fix",
        "theta6",
        "--quiet",
    )
    assert proc.returncode == 0, proc.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["fitted"][0]["after"]["mean_mm"] < s["fitted"][0]["before"]["mean_mm"]
    assert s["validation"][0]["after"]["rows"] == 300
    assert {"name": "theta6", "why": "fixed by the user (--fix)"} in s["fixed"]
    assert all(p["sigma"] is None or p["sigma"] >= 0 for p in s["parameters"])
    robot = Robot.from_file(out / "ur10-calibrated.yaml")
    assert "b.csv" in robot.sources["kinematics"]
    assert "plotly" in (out / "report.html").read_text()[:200000].lower()


def write_csv(path, rows, header):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def test_bad_input_gets_one_clear_message(ur10, series_b, tmp_path):
    data = series_b[0]
    with pytest.raises(ServoarmError, match=r"^15 poses for \d+ free parameters: give at least \d+ poses, or fix"):
        calibrate(ur10, [data.subset(slice(0, None, 100))])
    flat = MeasuredPoses("flat.csv", data.q[:200], data.position[:200] * [1, 1, 0])
    with pytest.raises(
        ServoarmError, match=r"flat.csv: the 200 measured positions lie within 0 mm \(RMS\) of one plane"
    ):
        calibrate(ur10, [flat])
    bad = data.position[:200].copy()
    bad[17, 1] = np.nan
    with pytest.raises(ServoarmError, match="nan.csv: positions of pose 17 are not finite"):
        calibrate(ur10, [MeasuredPoses("nan.csv", data.q[:200], bad)])
    with pytest.raises(ServoarmError, match="--fix d7: no such parameter"):
        calibrate(ur10, [data.subset(slice(0, 200))], CalibrationOptions(fix=("d7",)))
    with pytest.raises(ServoarmError, match="has no 'dynamics' block"):
        calibrate(Robot.load("kuka-kr6-r700-sixx"), [data.subset(slice(0, 200))], CalibrationOptions(compliance=True))
    with pytest.raises(ServoarmError, match="needs measured orientations"):
        calibrate(
            ur10, [MeasuredPoses("pos.csv", data.q[:200], data.position[:200])], CalibrationOptions(full_pose=True)
        )
    # A file without a column that the map names: the column map's reader says which.
    with open(SERIES_B) as f:
        header, *rows = list(csv.reader(f))[:50]
    keep = [i for i, h in enumerate(header) if h != "z_m"]
    write_csv(tmp_path / "no-z.csv", [[r[i] for i in keep] for r in rows], [header[i] for i in keep])
    proc = servoarm_cli(
        "calibrate", "ur10", tmp_path / "no-z.csv", "--columns", COLUMNS, "--out", tmp_path / "o", "--quiet"
    )
    assert proc.returncode == 2 and "z_m" in proc.stderr and proc.stderr.count("\n") == 1


def test_full_pose_fit_reduces_position_and_orientation_errors(ur10, series_b):
    data = series_b[0].subset(slice(0, None, 6))
    cal = calibrate(ur10, [data], CalibrationOptions(full_pose=True))

    def errors(x):
        t = cal.model.predict(x, 0)
        angle = Rotation.from_matrix(np.einsum("nji,njk->nik", data.rotation, t[:, :3, :3])).magnitude()
        return np.linalg.norm(t[:, :3, 3] - data.position, axis=1).mean(), angle.mean()

    (p0, r0), (p1, r1) = errors(cal.nominal.x), errors(cal.calibrated.x)
    assert p1 < 0.6 * p0 and p1 < 0.45e-3
    assert r1 < r0 and r1 < 1.5e-3  # the probe's orientation agrees to about 1 mrad (README: 0.08 deg)
    # With the target's orientation fitted, all of row 6 acts like the target frame.
    assert {"a6", "d6", "alpha6", "theta6"} <= set(cal.calibrated.fixed)
