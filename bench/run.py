"""Kinematics benchmarks: servoarm against the analytic OPW solver on PyPI (py-opw-kinematics),
measured in the same run, on the comau-nj130 (paper Table 3) and random joint vectors.

    python bench/run.py             # full run, writes bench/RESULTS.md
    python bench/run.py --smoke     # a few seconds, checks that everything runs; writes nothing
                                    # unless --output is given

Each figure is the median of the repeats with the spread as [min, max]. Every solver's answers
are checked (FK of each returned branch against the target pose), so that none looks fast by
being wrong.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
POSE_TOL_M = 1e-9  # and rad


def machine() -> str:
    cpu = "unknown CPU"
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def summary(values: list[float]) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values), "n": len(values)}


def time_repeats(fn, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def cpp_benchmark(robot, n: int, repeats: int) -> dict:
    """Build and run bench_kinematics.cpp (Release, same flags as the module) on `robot`."""
    build = ROOT / "build" / "bench"
    subprocess.run(["cmake", "-S", str(ROOT), "-B", str(build), "-G", "Ninja", "-DCMAKE_BUILD_TYPE=Release",
                    "-DSERVOARM_BUILD_BENCH=ON", f"-DPython_EXECUTABLE={sys.executable}"],
                   check=True, capture_output=True)
    subprocess.run(["cmake", "--build", str(build), "--target", "bench_kinematics"], check=True, capture_output=True)
    values = np.concatenate([robot.dh.ravel(), robot.tool.ravel(), robot.lower, robot.upper])
    out = subprocess.run([str(build / "bench_kinematics"), str(n), str(repeats), *map(repr, values.tolist())],
                         check=True, capture_output=True, text=True).stdout
    data = json.loads(out)
    return {"fk_ns": summary(data["fk_ns"]), "ik8_ns": summary(data["ik8_ns"])}


def pose_error(fk_batch, q: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The larger of position error [m] and rotation angle [rad] of FK(q) (N, 8, 6) against
    targets (N, 4, 4), per branch."""
    from servoarm.poses import rotation_angle
    t = fk_batch(q.reshape(-1, 6)).reshape(q.shape[0], q.shape[1], 4, 4)
    position = np.linalg.norm(t[..., :3, 3] - targets[:, None, :3, 3], axis=-1)
    return np.maximum(position, rotation_angle(targets[:, None, :3, :3], t[..., :3, :3]))


def python_benchmarks(robot, n: int, repeats: int) -> dict:
    rng = np.random.default_rng(0)
    q = rng.uniform(robot.lower, robot.upper, (n, 6))
    poses = robot.fk_batch(q)
    results = {}

    fk_times = time_repeats(lambda: robot.fk_batch(q), repeats)
    results["servoarm_fk_batch"] = summary([n / t for t in fk_times])
    batch = robot.ik_batch(poses)
    ik_times = time_repeats(lambda: robot.ik_batch(poses), repeats)
    results["servoarm_ik_batch"] = summary([n / t for t in ik_times])
    err = pose_error(robot.fk_batch, batch.q, poses)
    reaching = (batch.status & 16) == 0
    results["servoarm_failures"] = int(np.sum(np.where(reaching, err, 0) > POSE_TOL_M))
    results["servoarm_branches"] = int(reaching.sum())

    try:
        from py_opw_kinematics import _internal as opw
    except ImportError:
        results["peer"] = None
        return results
    # comau-nj130 as the OPW set of comau-nj130-data.md 2.2 (c3 = d4 of Table 3), radians and metres.
    model = opw.KinematicModel(a1=0.4, a2=-0.21, b=0.0, c1=0.55, c2=0.86, c3=0.7615773, c4=0.21,
                               offsets=(0, 0, 0, 0, 0, 0), flip_axes=(True, False, True, True, False, True))
    peer = opw.Robot(model, degrees=False)
    flat = np.ascontiguousarray(poses.reshape(n, 16))
    peer_q = peer.reach(flat, threads=1)[0]
    peer_times = time_repeats(lambda: peer.reach(flat, threads=1), repeats)
    results["peer"] = "py-opw-kinematics " + _version("py-opw-kinematics")
    q_controller = np.ascontiguousarray(robot.controller_from_dh(q))
    results["peer_fk_batch"] = summary([n / t for t in time_repeats(lambda: peer.batch_forward(q_controller),
                                                                    repeats)])
    results["peer_ik_batch"] = summary([n / t for t in peer_times])
    # The peer's joints are controller angles of the OPW model: map them to DH and check them.
    finite = np.all(np.isfinite(peer_q), axis=2)
    dh = robot.dh_from_controller(np.where(finite[..., None], peer_q, 0.0))
    err = pose_error(robot.fk_batch, dh, poses)
    results["peer_failures"] = int(np.sum(finite & (err > POSE_TOL_M)))
    results["peer_branches"] = int(finite.sum())
    return results


def closed_loop_benchmark(robot, repeats: int, seconds: float) -> dict:
    """The six-axis cascade at 125 us / 4 ms on the rigid multi-body model: a rest-to-rest
    quintic joint move between the paper's P1 and P2 (IK in the P0 configuration)."""
    from servoarm import _core
    from servoarm.paper import P1, P2, joints_at
    from servoarm.simulate import SimulationOptions, simulate

    ends = [joints_at(robot, p) for p in (P1, P2)]
    T = robot.dynamics.sample_times.position
    t = np.arange(int(round(seconds / T)) + 1) * T
    x = np.clip(t / (0.8 * seconds), 0, 1)
    s = 10 * x**3 - 15 * x**4 + 6 * x**5
    sd = (30 * x**2 - 60 * x**3 + 30 * x**4) / (0.8 * seconds)
    q = ends[0] + s[:, None] * (ends[1] - ends[0])
    v = sd[:, None] * (ends[1] - ends[0])
    opts = SimulationOptions(velocity_feedforward=1.0)
    simulate(robot, None, q, v_targets=v, options=opts)  # warm up
    walls = time_repeats(lambda: simulate(robot, None, q, v_targets=v, options=opts), repeats)
    steps = (len(t) - 1) * round(T / robot.dynamics.sample_times.current)
    aba = [_core.time_forward_dynamics_motor(robot.dynamics._core, q[0], v[len(v) // 2], np.ones(6), 20000)
           for _ in range(repeats)]
    return {"simulated_s": float(t[-1]), "steps": steps, "wall": summary(walls),
            "realtime": summary([t[-1] / w for w in walls]), "step_us": summary([w / steps * 1e6 for w in walls]),
            "aba_us": summary([a * 1e6 for a in aba])}


def planning_benchmark(robot, repeats: int, seconds: float) -> dict:
    """Planning and IK of one LIN of `seconds` sampled at T_Ax (issue 5)."""
    from servoarm.paper import P1, P2, joints_at
    from servoarm.poses import Pose
    from servoarm.setpoints import CartesianLimits, Lin, Planner

    start = joints_at(robot, P1)
    p2 = Pose.from_xyzabc(P2, "paper")
    length = float(np.linalg.norm(p2.position - robot.fk(start).position))
    planner = Planner(robot, CartesianLimits(speed=length / seconds, acceleration=2.0, jerk=20.0))
    plan = planner.plan([Lin(p2)], start)
    walls = time_repeats(lambda: planner.plan([Lin(p2)], start), repeats)
    return {"duration_s": float(plan.t[-1]), "samples": len(plan.t), "ms": summary([w * 1e3 for w in walls])}


def ik_round_trips(n: int) -> list[dict]:
    """IK of FK of n random joint vectors inside the limits of every bundled robot: does a usable
    branch give the joints back (mod 2 pi, 1e-8 rad), and does every reaching branch give the
    pose back (1e-9 m and rad)?"""
    from servoarm import _core
    from servoarm.poses import rotation_angle
    from servoarm.robot import Robot, bundled_robot_files

    rows = []
    for name in sorted(bundled_robot_files()):
        robot = Robot.load(name)
        rng = np.random.default_rng(1)
        missed = wrong = 0
        for chunk in range(0, n, 100_000):
            q = rng.uniform(robot.lower, robot.upper, (min(100_000, n - chunk), 6))
            t = robot.fk_batch(q)
            batch = robot.ik_batch(t)
            dq = np.abs((batch.q - q[:, None] + np.pi) % (2 * np.pi) - np.pi).max(axis=2)
            missed += int(np.sum(np.where(batch.usable, dq, np.inf).min(axis=1) > 1e-8))
            back = robot.fk_batch(batch.q.reshape(-1, 6)).reshape(-1, 8, 4, 4)
            err = np.maximum(np.linalg.norm(back[..., :3, 3] - t[:, None, :3, 3], axis=-1),
                             rotation_angle(t[:, None, :3, :3], back[..., :3, :3]))
            wrong += int(np.sum(err[(batch.status & _core.BRANCH_UNREACHABLE) == 0] > 1e-9))
        rows.append({"robot": name, "n": n, "not_recovered": missed, "wrong_pose": wrong})
    return rows


def _version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(dist)
    except PackageNotFoundError:
        return "?"


def fmt(s: dict, scale: float = 1.0, digits: int = 0) -> str:
    return f"{s['median'] * scale:,.{digits}f} [{s['min'] * scale:,.{digits}f}, {s['max'] * scale:,.{digits}f}]"


def report(cpp: dict, py: dict, loop: dict, plan: dict, trips: list, n: int, repeats: int, command: str) -> str:
    lines = [
        "# servoarm benchmarks",
        "",
        f"- machine: {machine()}",
        f"- date: {datetime.datetime.now().strftime('%Y-%m-%d %H:%M')}",
        f"- command: `{command}`",
        f"- workload: comau-nj130 (paper Table 3), {n:,} random joint vectors inside the limits, "
        f"{repeats} repeats; median [min, max]",
        "",
        "## Kinematics (issue 2)",
        "",
        "| measure | servoarm | peer | servoarm / peer |",
        "|---|---|---|---|",
        f"| FK per pose, C++ loop [ns] | {fmt(cpp['fk_ns'], digits=1)} | | |",
        f"| IK, all 8 branches per pose, C++ loop [ns] (aim: at most 1000) | {fmt(cpp['ik8_ns'], digits=1)} | | |",
    ]
    if py.get("peer"):
        ratio = py["servoarm_fk_batch"]["median"] / py["peer_fk_batch"]["median"]
        lines.append(f"| FK, Python batch [poses/s] | {fmt(py['servoarm_fk_batch'])} | {fmt(py['peer_fk_batch'])} | "
                     f"{ratio:.2f} |")
        ratio = py["servoarm_ik_batch"]["median"] / py["peer_ik_batch"]["median"]
        lines.append(f"| IK, all 8 branches, Python batch [poses/s] (aim: at least 500,000) | "
                     f"{fmt(py['servoarm_ik_batch'])} | {fmt(py['peer_ik_batch'])} | {ratio:.2f} |")
    else:
        lines.append(f"| FK, Python batch [poses/s] | {fmt(py['servoarm_fk_batch'])} | not installed | |")
        lines.append(f"| IK, all 8 branches, Python batch [poses/s] (aim: at least 500,000) | "
                     f"{fmt(py['servoarm_ik_batch'])} | not installed | |")
    lines += [
        "",
        f"Answers checked: servoarm returned {py['servoarm_branches']:,} branches that reach the pose, "
        f"{py['servoarm_failures']} of them off by more than {POSE_TOL_M:g} m or rad.",
    ]
    if py.get("peer"):
        lines.append(f"Peer: {py['peer']} (Rust, `Robot.reach`, all 8 branches, threads=1), "
                     f"{py['peer_branches']:,} finite branches, {py['peer_failures']} of them off by more than "
                     f"{POSE_TOL_M:g} m or rad.")
    ratio = loop["step_us"]["median"] / loop["aba_us"]["median"]
    lines += [
        "",
        "## Closed loop (issue 4)",
        "",
        f"comau-nj130, six cascades (current equivalent, speed PI at 125 us, position P at 4 ms) against the "
        f"rigid multi-body model, semi-implicit Euler at 125 us; a {loop['simulated_s']:g} s quintic joint move "
        f"P1 -> P2 ({loop['steps']:,} control steps).",
        "",
        "| measure | servoarm | peer: the motor-side forward dynamics, one pinocchio::aba and the gear friction (C++) | servoarm / peer |",
        "|---|---|---|---|",
        f"| one control step, all six axes [us] (aim: at most 1.5 ABA) | {fmt(loop['step_us'], digits=2)} | "
        f"{fmt(loop['aba_us'], digits=2)} | {ratio:.2f} |",
        f"| simulated seconds per wall-clock second (aim: about 40) | {fmt(loop['realtime'], digits=1)} | | |",
        "",
        "## Setpoints (issue 5)",
        "",
        f"The paper's LIN P1 -> P2 taking {plan['duration_s']:.2f} s, Ruckig profile, sampled every 4 ms "
        f"({plan['samples']:,} poses), IK along the path with configuration continuity and the joint-limit check.",
        "",
        "| measure | servoarm |",
        "|---|---|",
        f"| planning and IK of the whole move [ms] (aim: under 10) | {fmt(plan['ms'], digits=2)} |",
        "",
        "## IK round trips",
        "",
        "Random joint vectors inside each robot's limits: FK, then IK (all branches). Not recovered: no usable",
        "branch gives the joints back within 1e-8 rad (mod 2 pi; near singularities only the pose is determined).",
        "Wrong pose: a branch that reaches the pose but misses it by more than 1e-9 m or rad.",
        "",
        "| robot | round trips | not recovered | wrong pose |",
        "|---|---|---|---|",
        *(f"| {r['robot']} | {r['n']:,} | {r['not_recovered']} | {r['wrong_pose']} |" for r in trips),
    ]
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny sizes: checks that the suite runs")
    parser.add_argument("--output", type=Path, help="where to write the report (default bench/RESULTS.md, "
                                                    "none with --smoke)")
    args = parser.parse_args()
    n, repeats = (2_000, 3) if args.smoke else (200_000, 15)
    from servoarm.robot import Robot
    robot = Robot.load("comau-nj130")
    cpp = cpp_benchmark(robot, n, repeats)
    py = python_benchmarks(robot, n, repeats)
    loop = closed_loop_benchmark(robot, repeats, 0.5 if args.smoke else 3.0)
    plan = planning_benchmark(robot, repeats, 1.0 if args.smoke else 10.0)
    trips = ik_round_trips(2_000 if args.smoke else 1_000_000)
    command = "python bench/run.py" + (" --smoke" if args.smoke else "")
    text = report(cpp, py, loop, plan, trips, n, repeats, command)
    print(text)
    output = args.output or (None if args.smoke else ROOT / "bench" / "RESULTS.md")
    if output is not None:
        tmp = output.with_name(output.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
