"""Replay of a real KR300 recording through the twin (servoarm.twin.replay, servoarm replay):
its published controller, the full-model torque feedforward, and the comparison with what was
measured, elastic against rigid joints."""

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import servoarm_cli
from servoarm.io.columnmap import load_recording
from servoarm.model.elasticity import without_elasticity
from servoarm.model.robot import Robot
from servoarm.twin.replay import read_controllers, replay

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data" / "kuka-kr300"
COLUMNS = ROOT / "examples" / "columns" / "kuka-kr300.yaml"
CONTROLLER = ROOT / "examples" / "controllers" / "kuka-kr300-published.yaml"


@pytest.fixture(scope="module")
def replays():
    robot = Robot.load("kuka-kr300-r2500-ultra")
    recording = load_recording(DATA / "trajectory-B.csv", COLUMNS, robot.dynamics.drive.gear_ratio)
    out = {}
    for name, twin in (("elastic", robot), ("rigid", without_elasticity(robot))):
        out[name] = replay(twin, recording, read_controllers(CONTROLLER, twin), substeps=3)
    return out


def test_published_gains_as_the_cascade_holds_them():
    robot = Robot.load("kuka-kr300-r2500-ultra")
    c = read_controllers(CONTROLLER, robot)
    G = robot.dynamics.drive.gear_ratio
    # tau = K_P (K_v G e + G e') reproduces K_pos_eff = 572.96 Nm/rad and K_vel_eff of the source.
    k_vel = np.array(
        [
            1046.4183617769154,
            1137.6396970961193,
            1073.4246358462135,
            63.12320263748607,
            68.44127465456364,
            44.07859945638432,
        ]
    )
    assert [a.K_P * g for a, g in zip(c, G)] == pytest.approx(k_vel, rel=1e-12)
    assert [a.K_P * a.K_v * g for a, g in zip(c, G)] == pytest.approx([10 * 180 / np.pi] * 6, rel=1e-12)
    assert all(a.T_n is None and a.T_Gn == 0 for a in c)


def test_the_twin_follows_the_recording(replays):
    r = replays["elastic"]
    assert r.t[-1] == pytest.approx(10.0, abs=0.005)
    # The link encoders of axes 1-3 follow within the tracking the README states (0.2-0.4 deg).
    assert np.all(r.channels["link_angle"].errors["rmse"] < np.radians(0.25))
    # Motor torques: the closed loop predicts them less well than inverse dynamics from the
    # measured angles (R^2 0.95-0.97 on axes 1-3), but still closely on the big axes.
    assert np.all(r.channels["motor_torque"].errors["r2"][:3] > 0.75)


def test_replay_command(tmp_path):
    proc = servoarm_cli(
        "replay",
        "kuka-kr300-r2500-ultra",
        DATA / "trajectory-B.csv",
        "--columns",
        COLUMNS,
        "--controller",
        CONTROLLER,
        "--substeps",
        "3",
        "--rigid",
        "--out",
        tmp_path,
        "--quiet",
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary) == {"elastic", "rigid"}
    channel = summary["elastic"]["channels"]["link_minus_motor"]
    assert channel["axes"] == [1, 2, 3] and len(channel["rmse"]) == 3 and len(channel["nrmse"]) == 3
    assert (tmp_path / "report.html").stat().st_size > 1e5
    header = (tmp_path / "series.csv").read_text().splitlines()[0]
    assert "link_minus_motor_1_measured_rad" in header and "motor_torque_6_rigid_Nm" in header
    bad = servoarm_cli(
        "replay",
        "kuka-kr300-r2500-ultra",
        DATA / "trajectory-B.csv",
        "--columns",
        ROOT / "examples" / "columns" / "ur10-laser-tracker.yaml",
        "--out",
        tmp_path / "x",
    )
    assert bad.returncode == 2 and "servoarm replay: error" in bad.stderr


def test_elastic_twin_predicts_the_link_motor_difference_better_than_the_rigid_one(replays):
    elastic = replays["elastic"].channels["link_minus_motor"]
    rigid = replays["rigid"].channels["link_minus_motor"]
    assert elastic.axes == rigid.axes == (0, 1, 2)
    # The rigid twin predicts no difference: its error is the measured variation itself (~110″).
    assert np.allclose(rigid.predicted, 0, atol=1e-12)
    assert rigid.errors["rmse"] == pytest.approx(np.std(rigid.measured, axis=0), rel=1e-9)
    assert np.all(elastic.errors["rmse"] < rigid.errors["rmse"]), (elastic.errors["rmse"], rigid.errors["rmse"])
