"""Benchmarks of servoarm against the tools users would pick instead, measured in the same run:
kinematics against the analytic OPW solver on PyPI (py-opw-kinematics); the paper's closed-loop
job against the same model and cascades in a Python loop on Pinocchio, MuJoCo and Robotics
Toolbox for Python (bench/peers.py, bench/closed_loop.py); IK against RTB, ikpy, a Pinocchio
damped-least-squares loop and py-opw-kinematics (bench/ik_peers.py, bench/ik_compare.py); the
scaling of the closed loop with length, log rate and memory; planning; IK round trips.

    make bench                      # = python bench/run.py: full run, writes bench/RESULTS.md
    python bench/run.py --smoke     # a few seconds, checks that everything runs; writes nothing
                                    # unless --output (Markdown) or --json is given

Each figure is the median of the repeats with the spread as [min, max]. Every solver's answers
are checked (FK of each returned branch against the target pose), and every closed loop's TCP
against servoarm's and against a finer-step reference, so that none looks fast by being wrong.
A peer that is not installed is reported as such (Robotics Toolbox for Python is not in the
`test` extra: `pip install roboticstoolbox-python`).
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
from dataclasses import dataclass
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
    return (
        f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python {platform.python_version()}"
    )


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
    subprocess.run(
        [
            "cmake",
            "-S",
            str(ROOT),
            "-B",
            str(build),
            "-G",
            "Ninja",
            "-DCMAKE_BUILD_TYPE=Release",
            "-DSERVOARM_BUILD_BENCH=ON",
            f"-DPython_EXECUTABLE={sys.executable}",
        ],
        check=True,
        capture_output=True,
    )
    subprocess.run(["cmake", "--build", str(build), "--target", "bench_kinematics"], check=True, capture_output=True)
    values = np.concatenate([robot.dh.ravel(), robot.tool.ravel(), robot.lower, robot.upper])
    out = subprocess.run(
        [str(build / "bench_kinematics"), str(n), str(repeats), *map(repr, values.tolist())],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    data = json.loads(out)
    return {"fk_ns": summary(data["fk_ns"]), "ik8_ns": summary(data["ik8_ns"])}


def pose_error(fk_batch, q: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The larger of position error [m] and rotation angle [rad] of FK(q) (N, 8, 6) against
    targets (N, 4, 4), per branch."""
    from servoarm.kinematics.poses import rotation_angle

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

    from ik_peers import opw_peer

    try:
        peer = opw_peer()
    except ImportError:
        results["peer"] = None
        return results
    flat = np.ascontiguousarray(poses.reshape(n, 16))
    peer_q = peer.reach(flat, threads=1)[0]
    peer_times = time_repeats(lambda: peer.reach(flat, threads=1), repeats)
    results["peer"] = "py-opw-kinematics " + _version("py-opw-kinematics")
    q_controller = np.ascontiguousarray(robot.controller_from_dh(q))
    results["peer_fk_batch"] = summary([n / t for t in time_repeats(lambda: peer.batch_forward(q_controller), repeats)])
    results["peer_ik_batch"] = summary([n / t for t in peer_times])
    # The peer's joints are controller angles of the OPW model: map them to DH and check them.
    finite = np.all(np.isfinite(peer_q), axis=2)
    dh = robot.dh_from_controller(np.where(finite[..., None], peer_q, 0.0))
    err = pose_error(robot.fk_batch, dh, poses)
    results["peer_failures"] = int(np.sum(finite & (err > POSE_TOL_M)))
    results["peer_branches"] = int(finite.sum())
    return results


def planning_benchmark(robot, repeats: int, seconds: float) -> dict:
    """Planning and IK of one LIN of `seconds` sampled at T_Ax (issue 5)."""
    from servoarm.twin.paper import P1, P2, joints_at
    from servoarm.kinematics.poses import Pose
    from servoarm.motion.moves import CartesianLimits, Lin
    from servoarm.motion.planner import Planner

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
    from servoarm.kinematics.poses import rotation_angle
    from servoarm.model.robot import Robot, bundled_robot_files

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
            err = np.maximum(
                np.linalg.norm(back[..., :3, 3] - t[:, None, :3, 3], axis=-1),
                rotation_angle(t[:, None, :3, :3], back[..., :3, :3]),
            )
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


def report(
    cpp: dict, py: dict, compare: dict, plan: dict, trips: list, n: int, repeats: int, command: str, load: tuple
) -> str:
    import elastic
    import sections

    lines = [
        "# servoarm benchmarks",
        "",
        f"- machine: {machine()}",
        f"- date: {datetime.datetime.now().strftime('%Y-%m-%d %H:%M')}",
        f"- load average (1 min) at the start and the end of the run: {load[0]:.2f}, {load[1]:.2f} "
        f"(the machine is shared: other work slows some repeats, hence the spreads)",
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
        lines.append(
            f"| FK, Python batch [poses/s] | {fmt(py['servoarm_fk_batch'])} | {fmt(py['peer_fk_batch'])} | "
            f"{ratio:.2f} |"
        )
        ratio = py["servoarm_ik_batch"]["median"] / py["peer_ik_batch"]["median"]
        lines.append(
            f"| IK, all 8 branches, Python batch [poses/s] (aim: at least 500,000) | "
            f"{fmt(py['servoarm_ik_batch'])} | {fmt(py['peer_ik_batch'])} | {ratio:.2f} |"
        )
    else:
        lines.append(f"| FK, Python batch [poses/s] | {fmt(py['servoarm_fk_batch'])} | not installed | |")
        lines.append(
            f"| IK, all 8 branches, Python batch [poses/s] (aim: at least 500,000) | "
            f"{fmt(py['servoarm_ik_batch'])} | not installed | |"
        )
    lines += [
        "",
        f"Answers checked: servoarm returned {py['servoarm_branches']:,} branches that reach the pose, "
        f"{py['servoarm_failures']} of them off by more than {POSE_TOL_M:g} m or rad.",
    ]
    if py.get("peer"):
        lines.append(
            f"Peer: {py['peer']} (Rust, `Robot.reach`, all 8 branches, threads=1), "
            f"{py['peer_branches']:,} finite branches, {py['peer_failures']} of them off by more than "
            f"{POSE_TOL_M:g} m or rad."
        )
    lines += [
        "",
        *sections.closed_loop_section(compare["loop"]),
        "",
        *sections.ik_section(compare["ik"]),
        "",
        *sections.scaling_section(compare["scaling"], compare["memory"]),
        "",
        *elastic.section(compare["elastic"], load),
    ]
    lines += [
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


@dataclass(frozen=True)
class Sizes:
    """How much each part measures: a full run, or the smoke run's few seconds."""

    n: int  # random joint vectors of the kinematics benchmark
    repeats: int  # of each servoarm figure
    loop_rounds: int  # of the closed-loop timing, each with one run of every peer
    loop_seconds: float  # of the paper job's targets (None: all of it, with its settling)
    ik_poses: int  # of the IK comparison
    ik_parts: int  # parts of the IK poses, timed apart
    lengths: tuple  # [s] of the scaling runs
    log_rates: tuple  # log_every values
    log_seconds: float  # [s] of the log-rate runs
    memory: tuple  # (seconds, log_every) of each peak-memory run
    plan_seconds: float
    round_trips: int


SMOKE = Sizes(2_000, 3, 1, 0.25, 40, 2, (0.25, 0.5, 1.0), (1, 32), 0.5, ((5.0, 32),), 1.0, 2_000)
FULL = Sizes(
    200_000,
    15,
    5,
    None,
    2_000,
    5,
    (3.75, 7.5, 15.0, 30.0, 60.0),
    (1, 4, 32, 320),
    15.0,
    ((60.0, 32), (60.0, 1)),
    10.0,
    1_000_000,
)
LOOP_PEERS = ["pinocchio", "mujoco", "rtb"]
IK_SOLVERS = ["servoarm", "opw", "pinocchio", "rtb", "ikpy"]


def comparisons(robot, size: Sizes) -> dict:
    """The measurements of issue 8 (closed loop against peers, IK against peers, scaling) and of
    issue 15 (the elastic closed loop against the rigid one)."""
    import closed_loop
    import elastic
    import ik_compare

    job = closed_loop.paper_job(robot)
    loop_job = job if size.loop_seconds is None else job.cut(size.loop_seconds, 0.0)
    loop = closed_loop.servoarm_vs_peers(loop_job, LOOP_PEERS, size.repeats, size.loop_rounds)
    ik = ik_compare.ik_comparison(robot, size.ik_poses, size.ik_parts, IK_SOLVERS)
    scaling = closed_loop.scaling(
        job, list(size.lengths), list(size.log_rates), size.log_seconds, max(3, size.repeats // 3)
    )
    memory = [closed_loop.peak_memory(seconds, every) for seconds, every in size.memory]
    elastic_loop = elastic.measure(size.repeats, short=size.loop_seconds is not None)
    return {"loop": loop, "ik": ik, "scaling": scaling, "memory": memory, "elastic": elastic_loop}


def write_atomically(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny sizes: checks that the suite runs")
    parser.add_argument(
        "--output", type=Path, help="where to write the report (default bench/RESULTS.md, none with --smoke)"
    )
    parser.add_argument("--json", type=Path, help="also write the measurements of issue 8 as JSON here")
    args = parser.parse_args()
    size = SMOKE if args.smoke else FULL
    from servoarm.model.robot import Robot

    robot = Robot.load("comau-nj130")
    load_start = os.getloadavg()[0]
    cpp = cpp_benchmark(robot, size.n, size.repeats)
    py = python_benchmarks(robot, size.n, size.repeats)
    compare = comparisons(robot, size)
    plan = planning_benchmark(robot, size.repeats, size.plan_seconds)
    trips = ik_round_trips(size.round_trips)
    command = "python bench/run.py --smoke" if args.smoke else "make bench (= .venv/bin/python bench/run.py)"
    import speed  # issue 14: single calls and kinematics per pose, interleaved with py-opw-kinematics

    speed_calls = speed.single_calls(robot, *((2, 200) if args.smoke else ()))
    speed_kinematics = speed.kinematics_per_pose(robot, *((2000, 1) if args.smoke else ()))
    text = report(cpp, py, compare, plan, trips, size.n, size.repeats, command, (load_start, os.getloadavg()[0]))
    text += "\n" + "\n".join(speed.section(speed_calls, speed_kinematics, (load_start, os.getloadavg()[0]))) + "\n"
    import control_step  # issue 14: one control step against its forward dynamics and the Python loops

    step = control_step.measure(robot, 2 if args.smoke else control_step.ROUNDS, size.loop_seconds)
    text += "\n" + "\n".join(control_step.section(step, (load_start, os.getloadavg()[0]))) + "\n"
    print(text)
    output = args.output or (None if args.smoke else ROOT / "bench" / "RESULTS.md")
    if output is not None:
        write_atomically(output, text)
    if args.json is not None:
        write_atomically(args.json, json.dumps(compare, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
