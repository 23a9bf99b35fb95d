"""Compensation on the twin: the paper's P1 -> P2 without feedforward and a CIRC, each checked
by running the compensated job with `servoarm run`; the lag model, the learning filter's bound,
the joint limits, divergence, and the joint-target move of task files."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import servoarm_cli
from test_jobs import open_in_chromium

from servoarm.io.errors import ServoarmError
from servoarm.model.robot import Robot, bundled_robot_files
from servoarm.motion.moves import JointPath
from servoarm.motion.plan import joint_derivatives
from servoarm.motion.planner import Planner
from servoarm.motion.task import read_joints_csv
from servoarm.studies import compensation as comp
from servoarm.twin.job import read_job
from servoarm.twin.paper import paper_job

EXAMPLE = Path(__file__).parent.parent / "examples" / "jobs" / "circ-no-feedforward.yaml"


def run_compensated(out: Path, tmp: Path) -> dict:
    """`servoarm run` of the compensated job in `out`; its summary."""
    proc = servoarm_cli("run", out / "compensated-job.yaml", "--out", tmp, "--quiet")
    assert proc.returncode == 0, proc.stderr
    return json.loads((tmp / "summary.json").read_text())


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    """The paper's P1 -> P2 without feedforward (6 mm of lag), compensated by both methods."""
    job = paper_job(Robot.load("comau-nj130"), velocity_feedforward=0.0, torque_feedforward=0.0)
    result = comp.compensate(job, "both", iterations=3)
    out = tmp_path_factory.mktemp("paper")
    comp.write_compensation(result, out)
    return result, out


def test_paper_move_without_feedforward_falls_a_hundred_times(paper, tmp_path):
    result, out = paper
    summary = json.loads((out / "summary.json").read_text())
    before = summary["before"]
    assert 5.5 < before["max_deviation_mm"]["x"] < 6.5 and 5.5 < before["max_deviation_mm"]["y"] < 6.5
    run = run_compensated(out, tmp_path)
    after = run["tcp"]
    # At equal times against the original planned TCP, on the same time span.
    assert run["duration_s"] == pytest.approx(float(result.before.sim.t[-1]), abs=1e-9)
    assert after["max_distance_mm"] == pytest.approx(summary["after"]["max_distance_mm"], rel=1e-9)
    for a in "xyz":
        assert before["max_deviation_mm"][a] / max(after["max_deviation_mm"][a], 1e-6) > 3
    assert before["max_distance_mm"] / after["max_distance_mm"] > 100
    assert run["limits_reached"] == []
    for name in comp.OUTPUT_FILES:
        assert (out / name).stat().st_size > 0
    assert len(summary["iterations"]) == 4 and summary["iterations"][0]["iteration"] == 0
    assert "Iterations" in (out / "report.html").read_text()
    page = open_in_chromium(out / "report.html")
    assert page["errors"] == [] and page["requests"] == [] and page["plots"] == [True] * 5


def test_corrected_targets_csv_is_in_controller_degrees(paper):
    result, out = paper
    robot = result.job.robot
    q, reference = read_joints_csv(out / "corrected-targets.csv", robot, "controller")
    assert np.abs(q - result.targets).max() < 1e-12 and np.abs(reference - result.reference).max() < 1e-12
    header = (out / "corrected-targets.csv").read_text().splitlines()[0]
    assert '"q1_deg"' in header and '"reference_q6_deg"' in header
    # The NJ130 controller counts J1 the other way: the paper's P2 has J1 = -90 deg.
    last = np.loadtxt(out / "corrected-targets.csv", delimiter=",", skiprows=1)[-1]
    assert last[7] == pytest.approx(-90.0, abs=0.01)
    # Compensating the compensated job into its own folder would replace what it reads.
    proc = servoarm_cli("compensate", out / "compensated-job.yaml", "--out", out)
    assert proc.returncode == 2 and "compensated-job.yaml, corrected-targets.csv, which this run reads" in proc.stderr


def test_inverse_alone_shifts_by_the_ramp_lag(tmp_path):
    job = paper_job(Robot.load("comau-nj130"), velocity_feedforward=0.0, torque_feedforward=0.0)
    # A P position loop follows a ramp v with the error v / K_v: a delay of 1 / K_v.
    lags = comp.cascade_lags(job.robot, job.controllers, job.options, job.task.start)
    assert lags == pytest.approx([1 / t.K_v for t in job.controllers], rel=1e-3)
    result = comp.compensate(job, "inverse")
    s = result.summary()
    assert len(s["iterations"]) == 1 and s["learning_filter"] is None
    assert s["reduction"]["max_distance"] > 10


def test_circ_learning_from_zero_and_on_a_perturbed_payload(tmp_path):
    job = read_job(EXAMPLE)
    result = comp.compensate(job, "learning", iterations=4)
    entries = result.iterations
    before = comp.deviation(result.before)
    # Iteration 0 runs the plan's own joints as a joint-target move: the original run.
    assert entries[0]["max_distance_mm"] == pytest.approx(before.max_distance_mm, rel=1e-9)
    assert before.max_distance_mm > 5
    assert before.max_distance_mm / min(e["max_distance_mm"] for e in entries) > 100
    comp.write_compensation(result, tmp_path / "out")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    run = run_compensated(tmp_path / "out", tmp_path / "run")
    assert run["tcp"]["max_distance_mm"] == pytest.approx(summary["after"]["max_distance_mm"], rel=1e-9)
    assert summary["reduction"]["max_distance"] > 100
    # Computed on 30 kg, run with 27 and 33 kg: still far better than without.
    assert [r["perturbation"] for r in summary["robustness"]] == ["payload x0.9", "payload x1.1"]
    for r in summary["robustness"]:
        assert r["reduction"] > 10


def test_learning_filter_bound_and_divergence():
    job = paper_job(Robot.load("comau-nj130"), velocity_feedforward=0.0, torque_feedforward=0.0, settle_time=0.1)
    f, bounds = comp.design_learning_filter(job.robot, job.controllers, job.options, job.task.start)
    assert all(max(b) < comp.MAX_BOUND for b in bounds.values()) and f.cutoff == (30.0,) * 6
    T = f.T
    w = np.linspace(0.5, np.pi / T, 2000)
    P = comp.closed_loop_response(job.robot, job.controllers, job.options, w, job.task.start)
    # A gain of 3 overshoots every low frequency: |1 - 3 P| -> 2 > 1.
    bad = comp.LearningFilter(f.lead, f.cutoff, T, gain=3.0)
    assert bad.bound(P, w).min() > 1.5
    with pytest.raises(comp.CompensationDiverged, match="learning diverges: iteration"):
        comp.compensate(job, "learning", iterations=6, learning_filter=bad)


def test_cap_to_limits_keeps_range_speed_and_acceleration():
    robot = Robot.load("comau-nj130")
    T = 0.004
    x = np.arange(500) / 499
    smooth = 10 * x**3 - 15 * x**4 + 6 * x**5  # from rest to rest in 2 s
    reference = np.zeros((500, 6))
    reference[:, 0] = 1.5 * smooth  # 1.41 rad/s at most, below the 1.92 rad/s limit
    reference[:, 4] = (robot.upper[4] - 0.01) * smooth
    correction = np.zeros_like(reference)
    correction[:, 0] = 0.8 * smooth  # adds 0.75 rad/s: beyond the speed limit
    correction[:, 4] = 0.05 * smooth  # beyond the joint range at the end
    targets, capped = comp.cap_to_limits(robot, reference, correction, T)
    qd, qdd, _ = joint_derivatives(targets, T)
    assert np.all(targets <= robot.upper + 1e-12) and np.all(targets >= robot.lower - 1e-12)
    assert np.all(np.abs(qd) <= robot.velocity * (1 + 1e-6))
    assert np.all(np.abs(qdd) <= robot.acceleration * (1 + 1e-6))
    names = {(c["axis"], c["limit"]) for c in capped}
    assert (1, "joint speed") in names and (5, "joint range") in names
    # Where no limit binds, the correction is kept whole.
    assert targets[100, 4] == pytest.approx(reference[100, 4] + correction[100, 4], abs=1e-12)
    assert np.all(targets[:, 1:4] == 0)
    # At the speed peak the limit leaves (1.92 / 1.41 * 1.5 - 1.5) / 0.8 = 0.68 of the correction.
    kept = (targets[250, 0] - reference[250, 0]) / correction[250, 0]
    assert 0.6 < kept < 0.681
    # And the planner takes the targets without slowing them down.
    Planner(robot, on_joint_limit="refuse").plan([JointPath(targets)], targets[0])


def test_bad_arguments_and_joint_csv_errors(tmp_path):
    job = read_job(EXAMPLE)
    with pytest.raises(ServoarmError, match="--method 'fast' is unknown"):
        comp.compensate(job, "fast")
    with pytest.raises(ServoarmError, match="--iterations -1"):
        comp.compensate(job, "learning", iterations=-1)
    proc = servoarm_cli("compensate", EXAMPLE, "--out", tmp_path / "o", "--iterations", "-2")
    assert proc.returncode == 2 and "--iterations -2" in proc.stderr and "Traceback" not in proc.stderr
    robot = job.robot
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad\n0,0,0,0,0,0\n")
    with pytest.raises(ServoarmError, match="q6 are missing"):
        read_joints_csv(bad, robot)
    bad.write_text("t_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad\n0,0,0,0,0,0,0\n0.005,0,0,0,0,0,0\n")
    with pytest.raises(ServoarmError, match="every T_Ax = 0.004 s"):
        read_joints_csv(bad, robot)
    with pytest.raises(ServoarmError, match="start 5.73 deg away"):
        Planner(robot).plan([JointPath(np.full((3, 6), 0.1))], np.zeros(6))


KR300_MOTOR_JOB = """format: servoarm-job/1
name: KR300 with motor encoders, slow LIN, 151.2 kg
robot: kr300-motor-encoders.yaml
task:
  units: {length: mm, angle: deg}
  angle_set: kuka
  start: {joints: [0, -90, 90, 0, 45, 0]}
  limits: {path_speed: 100, path_acceleration: 300}
  moves:
    - {type: lin, to: [1519.7, 60, 1500, 0, 45, 0]}
controller: {preset: consistent}
simulation: {fine_interpolation: true, settle_time: 0.3}
"""


@pytest.fixture(scope="module")
def kr300_motor(tmp_path_factory):
    """The bundled elastic KR300 with motor encoders on all axes (its consistent tuning holds
    them; with its link encoders on axes 1-3 it rings, docs/compensation.md) on a slow LIN,
    where the joint springs' static deflection under the 151.2 kg payload dominates."""
    folder = tmp_path_factory.mktemp("kr300-motor")
    text = bundled_robot_files()["kuka-kr300-r2500-ultra"].read_text()
    assert text.count(", feedback: link,") == 3
    (folder / "kr300-motor-encoders.yaml").write_text(text.replace(", feedback: link,", ", feedback: motor,"))
    (folder / "job.yaml").write_text(KR300_MOTOR_JOB)
    return read_job(folder / "job.yaml")


def test_elastic_kr300_pre_deflection_checked_by_servoarm_run(kr300_motor, tmp_path):
    job = kr300_motor
    result = comp.compensate(job, "inverse")
    comp.write_compensation(result, tmp_path / "out")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    before = summary["before"]["max_distance_mm"]
    assert before > 8  # the wrist's 10^4 Nm/rad springs under the payload: 37 mrad on A5
    run = run_compensated(tmp_path / "out", tmp_path / "run")
    assert run["tcp"]["max_distance_mm"] == pytest.approx(summary["after"]["max_distance_mm"], rel=1e-9)
    assert before / run["tcp"]["max_distance_mm"] > 10
    assert summary["limits_capped"] == [] and summary["process_wrench"] is None
    # Standing at the start, the motors stand off by the deflection that carries the holding
    # torques at the planned pose (the links there), as the simulator's springs hold them.
    dyn = job.robot.require_dynamics()
    start = result.reference[0]
    sim = result.after.sim
    sag = dyn.elasticity.deflection(dyn.holding_torque(start))[0]
    assert np.abs(sag).max() > 0.03
    assert np.abs(sim.q[0] - start).max() < 0.01 * np.abs(sag).max()
    assert sim.motor_angle[0] - sim.q[0] == pytest.approx(sag, abs=0.01 * np.abs(sag).max())
    # Computed on the nominal twin, run on one with the stiffness 20 % off: still better.
    stiffness = [r for r in summary["robustness"] if r["perturbation"].startswith("stiffness")]
    assert [r["perturbation"] for r in stiffness] == ["stiffness x0.8", "stiffness x1.2"]
    for r in summary["robustness"]:
        assert r["reduction"] > 3
    assert "stiffness x0.8" in (tmp_path / "out" / "report.html").read_text()


def test_elastic_kr300_under_a_process_wrench_checked_by_servoarm_run(kr300_motor, tmp_path):
    # 1 kN pushing down on the TCP the whole time, from the task file.
    job_file = kr300_motor.folder / "job.yaml"
    loaded = tmp_path / "loaded.yaml"
    loaded.write_text(
        job_file.read_text()
        .replace("robot: kr300-motor-encoders.yaml", f"robot: {job_file.parent / 'kr300-motor-encoders.yaml'}")
        .replace("  moves:", "  wrench: {frame: world, constant: [0, 0, -1000, 0, 0, 0]}\n  moves:")
    )
    job = read_job(loaded)
    result = comp.compensate(job, "both", iterations=2)
    comp.write_compensation(result, tmp_path / "out", with_robustness=False)
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["process_wrench"]["peak_force_N"] == pytest.approx(1000.0)
    assert s["before"]["max_distance_mm"] > 12
    run = run_compensated(tmp_path / "out", tmp_path / "run")
    assert run["process_wrench"]["peak_force_N"] == pytest.approx(1000.0)
    assert run["tcp"]["max_distance_mm"] == pytest.approx(s["after"]["max_distance_mm"], rel=1e-9)
    assert s["before"]["max_distance_mm"] / run["tcp"]["max_distance_mm"] > 10
    # Without the wrench in the pre-deflection the wrist's static deflection is left over.
    plain = comp.compensate(kr300_motor, "inverse")
    unloaded = comp.run_targets(comp.variant(job, settle_time=0.0), plain.targets, plain.reference, result.wrench)
    assert comp.deviation(unloaded).max_distance_mm > 5 * s["after"]["max_distance_mm"]
    # Learning alone finds it too: below a tenth within two iterations (13.9 -> 0.34 mm), and a
    # wrench given through Python replaces the task's.
    learned = comp.compensate(kr300_motor, "learning", iterations=2, wrench=result.wrench[: len(job.plan().q)])
    assert learned.iterations[0]["max_distance_mm"] == pytest.approx(s["before"]["max_distance_mm"], rel=1e-9)
    assert learned.summary()["reduction"]["max_distance"] > 10
