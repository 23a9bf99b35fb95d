"""Process wrenches (servoarm.motion.process): Altintas' milling force model against its closed-
form mean forces, and the task file's wrench (constant, CSV over time or path length, frames)."""

from types import SimpleNamespace

import numpy as np
import pytest

from servoarm.io.errors import ServoarmError
from servoarm.motion.process import MillingSpec, WrenchSpec, immersion, milling_force, process_wrench

# A 4-tooth 20 mm end mill at 3000 rpm, 0.1 mm/tooth, 5 mm deep, in aluminium-like coefficients.
MILL = dict(
    teeth=4,
    spindle_speed=3000 * 2 * np.pi / 60,
    feed_per_tooth=1e-4,
    axial_depth=5e-3,
    tool_diameter=0.02,
    cutting_coefficients=[796e6, 168e6, 222e6],
    edge_coefficients=[27.7e3, 43.6e3, 0],
)


def mean_force_closed_form(spec: MillingSpec) -> np.ndarray:
    """Altintas' mean forces per revolution, the model integrated over the immersion by hand."""
    start, end = immersion(spec.mode, spec.radial_width, spec.tool_diameter)
    n, a, c = spec.teeth, spec.axial_depth, spec.feed_per_tooth
    (kt, kr, ka), (et, er, ea) = spec.cutting_coefficients, spec.edge_coefficients

    def x(p):
        return n * a * c / (8 * np.pi) * (kt * np.cos(2 * p) - kr * (2 * p - np.sin(2 * p))) + n * a / (2 * np.pi) * (
            -et * np.sin(p) + er * np.cos(p)
        )

    def y(p):
        return n * a * c / (8 * np.pi) * (kt * (2 * p - np.sin(2 * p)) + kr * np.cos(2 * p)) - n * a / (2 * np.pi) * (
            et * np.cos(p) + er * np.sin(p)
        )

    def z(p):
        return n * a / (2 * np.pi) * (-ka * c * np.cos(p) + ea * p)

    return np.array([f(end) - f(start) for f in (x, y, z)])


@pytest.mark.parametrize("mode, width", [("up", 0.02), ("up", 0.005), ("down", 0.008)])
def test_milling_mean_force_is_the_closed_form(mode, width):
    spec = MillingSpec(**MILL, mode=mode, radial_width=width)
    revolution = 2 * np.pi / spec.spindle_speed
    t = (np.arange(200_000) + 0.5) / 200_000 * revolution
    mean = milling_force(t, spec).mean(axis=0)
    assert mean == pytest.approx(mean_force_closed_form(spec), rel=2e-4, abs=1e-3)
    if width == 0.02:  # a full slot: F_y = N a c K_tc / 4 + N a K_te / pi
        assert mean[1] == pytest.approx(4 * 5e-3 * 1e-4 * 796e6 / 4 + 4 * 5e-3 * 27.7e3 / np.pi, rel=2e-4)


def test_milling_force_repeats_at_the_tooth_passing_period():
    spec = MillingSpec(**MILL, radial_width=0.005)
    tooth = 2 * np.pi / spec.spindle_speed / spec.teeth  # 5 ms at 3000 rpm and 4 teeth
    t = np.linspace(0, 0.02, 801)
    assert milling_force(t + tooth, spec) == pytest.approx(milling_force(t, spec), abs=1e-6)
    force = milling_force(t, spec)
    # Quarter immersion (a_e = D/4): one tooth in the cut at a time, a cut 60 deg long of each 90 deg.
    assert np.mean(np.linalg.norm(force, axis=1) < 1e-9) == pytest.approx(1 - 60 / 90, abs=0.01)


def test_milling_refuses_a_cut_wider_than_the_cutter():
    with pytest.raises(ValueError, match="wider than the tool_diameter"):
        MillingSpec(**MILL, radial_width=0.03)


def plan_like(n=101, duration=1.0):
    """Setpoints along x at 0.2 m/s, the TCP turned 90 deg about world z (tool x = world y)."""
    t = np.linspace(0, duration, n)
    pose = np.tile(np.eye(4), (n, 1, 1))
    pose[:, :3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    pose[:, 0, 3] = 0.2 * t
    return SimpleNamespace(t=t, pose=pose)


def test_constant_wrench_in_tool_and_world_frames():
    plan = plan_like()
    tool = process_wrench(WrenchSpec(constant=[100, 0, 0, 0, 0, 5]), plan)
    assert tool[0] == pytest.approx([0, 100, 0, 0, 0, 5])  # tool x is world y
    world = process_wrench(WrenchSpec(frame="world", constant=[100, 0, 0, 0, 0, 5]), plan)
    assert world[-1] == pytest.approx([100, 0, 0, 0, 0, 5])


def test_csv_wrench_over_path_length_and_time(tmp_path):
    plan = plan_like()
    (tmp_path / "s.csv").write_text("s_mm,fx_N,fy_N,fz_N,mx_Nm,my_Nm,mz_Nm\n0,0,0,0,0,0,0\n200,0,0,-400,0,0,0\n")
    w = process_wrench(WrenchSpec(frame="world", csv="s.csv"), plan, tmp_path)
    assert w[50, 2] == pytest.approx(-200) and w[-1, 2] == pytest.approx(-400)  # half way along 0.2 m
    (tmp_path / "t.csv").write_text("t_s,fx_N,fy_N,fz_N,mx_Nm,my_Nm,mz_Nm\n0,0,0,0,0,0,0\n0.5,0,0,-400,0,0,0\n")
    with pytest.raises(ServoarmError, match=r"covers t_s 0 to 0.5 s, but the move runs from 0 to 1 s"):
        process_wrench(WrenchSpec(csv="t.csv"), plan, tmp_path)
    (tmp_path / "bad.csv").write_text("t_s,fx_N\n0,1\n1,2\n")
    with pytest.raises(ServoarmError, match="missing: fy, fz, mx, my, mz"):
        process_wrench(WrenchSpec(csv="bad.csv"), plan, tmp_path)


def test_wrench_spec_needs_one_source():
    with pytest.raises(ValueError, match="exactly one of"):
        WrenchSpec(constant=[0] * 6, csv="x.csv")
    with pytest.raises(ValueError, match="tool frame"):
        WrenchSpec(frame="world", milling=MillingSpec(**MILL, radial_width=0.01))


def test_milling_wrench_of_a_task_is_the_interval_mean():
    spec = MillingSpec(**MILL, radial_width=0.005)
    plan = plan_like(n=251, duration=1.0)  # setpoints every 4 ms, tooth passes every 5 ms
    w = process_wrench(WrenchSpec(milling=spec), plan)
    mean = mean_force_closed_form(spec)
    # No aliasing: every setpoint is the mean force over whole tooth periods (tool x = world y here).
    assert w[:, 1] == pytest.approx(np.full(251, mean[0]), rel=3e-3)  # 512-point quadrature
    assert w[:, 0] == pytest.approx(np.full(251, -mean[1]), rel=3e-3)
    assert w[:, 3:] == pytest.approx(np.zeros((251, 3)))


def test_a_jobs_process_wrench_deflects_the_elastic_twin_as_the_statics_say():
    """A constant force on the KR300 holding a pose (motor encoders on every axis, so that the
    loops hold the motors and the springs give): the run's deviation by the load is the TCP
    deflection of servoarm.model.elasticity at that pose."""
    from servoarm.model.elasticity import deflection
    from servoarm.model.robot import Robot
    from servoarm.model.robotfile import RobotSpec
    from servoarm.twin.job import Job, JobSpec, run_job

    data = Robot.load("kuka-kr300-r2500-ultra").spec.model_dump(exclude_none=True)
    for drive in data["dynamics"]["drives"]:
        drive["feedback"] = "motor"
    robot = Robot(RobotSpec.model_validate(data), "kr300, motor encoders")
    start = [20, -80, 100, 30, 40, -10]
    spec = JobSpec.model_validate(
        {
            "format": "servoarm-job/1",
            "robot": "kuka-kr300-r2500-ultra",
            "task": {
                "units": {"length": "m", "angle": "deg"},
                "angle_set": "paper",
                "start": {"joints": start},
                "moves": [{"type": "ptp", "joints": [20.5, -80, 100, 30, 40, -10], "dwell": 2.0}],
                "wrench": {"frame": "world", "constant": [0, 0, -200, 0, 0, 0]},
            },
            "controller": {"preset": "consistent"},
            "simulation": {"substeps": 3, "settle_time": 1.0},
        }
    )
    run = run_job(Job(spec, robot=robot))
    load = run.summary.process_wrench
    assert load.peak_force_N == pytest.approx(200)
    expected = deflection(robot, np.radians([20.5, -80, 100, 30, 40, -10]), [0, 0, -200, 0, 0, 0]).tcp_deflection[:3]
    final = load.deviation_by_load_mm.final_xyz  # at rest, 1 s after the move
    assert np.linalg.norm(expected) * 1e3 > 0.1  # a visible sag
    # within 10 %: the statics leave out gravity's own stiffness, about 5 % of K on the soft wrist
    assert final == pytest.approx(expected * 1e3, rel=0.1, abs=0.005)
