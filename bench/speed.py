"""Speed of servoarm's single calls from Python and of its C++ kinematics against
py-opw-kinematics, measured interleaved in one run (issue 14).

    .venv/bin/python bench/speed.py            # prints the Markdown section
    .venv/bin/python bench/speed.py --write    # and puts it into bench/RESULTS.md

Single calls: each round times every call (timeit, CALLS calls each) one after the other, so a
disturbance of the shared machine falls on all alike; each ratio is taken within its round
against py-opw-kinematics' bare `Robot.inverse` of a (4, 4) array. Kinematics per pose: rounds of
bench/bench_kinematics.cpp (C++ loop, all 8 IK branches) and py-opw-kinematics' batch form
(`Robot.reach`, threads=1) on random poses of comau-nj130 inside its limits.
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run import ROOT, cpp_benchmark, machine  # noqa: E402
from ik_peers import opw_peer  # noqa: E402
from sections import span  # noqa: E402

ROUNDS, CALLS = 15, 2000
POSES = 100_000
MARK_BEGIN, MARK_END = "<!-- speed.py: begin -->", "<!-- speed.py: end -->"


def single_calls(robot, rounds: int = ROUNDS, calls_per_round: int = CALLS) -> dict:
    """Per-call times [us] of each call in every round, and their ratios to the peer's."""
    from servoarm.kinematics.poses import Pose

    peer = opw_peer()
    q = np.array([0.3, 0.4, 0.5, 0.6, -0.7, 0.8])
    pose = robot.fk(q)
    matrix = np.ascontiguousarray(pose.matrix)
    position, rotation = pose.position.copy(), pose.rotation.copy()
    q_list, matrix_list, position_list, rotation_list = (
        q.tolist(),
        matrix.tolist(),
        position.tolist(),
        rotation.tolist(),
    )
    calls = {
        "py-opw-kinematics `Robot.inverse(4x4)` (bare, all branches)": lambda: peer.inverse(matrix),
        "`Robot.fk(q)`": lambda: robot.fk(q),
        "`Robot.ik(Pose)`": lambda: robot.ik(pose),
        "`Robot.ik(4x4 array)`": lambda: robot.ik(matrix),
        "`Robot.ik(4x4 array).solutions` (the result objects made)": lambda: robot.ik(matrix).solutions,
        "`Robot.ik(4x4 array).select(-1, -1, 1).nearest()`": lambda: robot.ik(matrix).select(-1, -1, 1).nearest(),
        "`Robot.jacobian(q)`": lambda: robot.jacobian(q),
        "`Pose(position, rotation)`": lambda: Pose(position, rotation),
        "`Robot.fk(list)`": lambda: robot.fk(q_list),
        "`Robot.ik(4x4 nested list)`": lambda: robot.ik(matrix_list),
        "`Pose(list, nested list)`": lambda: Pose(position_list, rotation_list),
    }
    times = {name: [] for name in calls}
    for _ in range(rounds):
        for name, call in calls.items():
            times[name].append(timeit.timeit(call, number=calls_per_round) / calls_per_round * 1e6)
    peer_name = next(iter(calls))
    ratios = {name: [t / p for t, p in zip(times[name], times[peer_name])] for name in calls}
    return {
        "times": times,
        "ratios": ratios,
        "peer": peer_name,
        "rounds": rounds,
        "calls": calls_per_round,
        "usable": len(robot.ik(pose).solutions),
    }


def kinematics_per_pose(robot, poses: int = POSES, rounds: int = ROUNDS // 3) -> dict:
    """ns per pose of servoarm's C++ FK and 8-branch IK and of py-opw-kinematics' batch forms."""
    peer = opw_peer()
    rng = np.random.default_rng(42)
    q = rng.uniform(robot.lower, robot.upper, (poses, 6))
    flat = np.ascontiguousarray(robot.fk_batch(q).reshape(poses, 16))
    q_controller = np.ascontiguousarray(robot.controller_from_dh(q))
    out = {"fk": [], "ik": [], "peer_fk": [], "peer_ik": [], "poses": poses}
    for _ in range(rounds):
        cpp = cpp_benchmark(robot, poses, 1)
        out["fk"].append(cpp["fk_ns"]["median"])
        out["ik"].append(cpp["ik8_ns"]["median"])
        out["peer_ik"].append(timeit.timeit(lambda: peer.reach(flat, threads=1), number=1) / poses * 1e9)
        out["peer_fk"].append(timeit.timeit(lambda: peer.batch_forward(q_controller), number=1) / poses * 1e9)
    return out


def section(calls: dict, kin: dict, load: tuple[float, float]) -> list[str]:
    lines = [
        MARK_BEGIN,
        "## Single calls and kinematics per pose (issue 14)",
        "",
        f"- machine: {machine()}; date: {datetime.datetime.now():%Y-%m-%d %H:%M}; load average (1 min) at "
        f"the start and the end: {load[0]:.2f}, {load[1]:.2f}. The machine is shared by up to 9 agents at "
        "once: absolute times vary by several times between runs, so read the ratios, each measured "
        "within one round of interleaved calls.",
        "- command: `.venv/bin/python bench/speed.py --write` (also part of `make bench`)",
        "",
        f"Single calls from Python, comau-nj130, one joint vector / its TCP pose ({calls['usable']} usable IK "
        f"solutions), {calls['rounds']} rounds of {calls['calls']:,} calls each; median [min, max]. Aim: at most the peer's bare "
        "call (ratio <= 1), with servoarm's checks of every input (done in C++ for plain float64 arrays, and for lists "
        "after their conversion to such arrays; tests/test_single_calls.py); `Robot.ik` makes its IKSolution objects when `solutions` is first read (`select` and `nearest` work on the arrays and make only the one returned).",
        "",
        "| call | per call [us] | / the peer's call, same round |",
        "|---|---|---|",
    ]
    for name, t in calls["times"].items():
        lines.append(f"| {name} | {span(t, digits=2)} | {span(calls['ratios'][name], digits=2)} |")
    ik_ratio = [a / b for a, b in zip(kin["ik"], kin["peer_ik"])]
    fk_ratio = [a / b for a, b in zip(kin["fk"], kin["peer_fk"])]
    lines += [
        "",
        f"Kinematics per pose, {kin['poses']:,} random poses inside the limits, {len(kin['ik'])} interleaved "
        "rounds: servoarm's C++ loop (bench/bench_kinematics.cpp, Release, no -march flags) and "
        "py-opw-kinematics' batch form (Rust, `reach` / `batch_forward`, threads=1, including its "
        "Python call once per batch).",
        "",
        "| measure | servoarm C++ [ns] | py-opw-kinematics batch [ns] | servoarm / peer |",
        "|---|---|---|---|",
        f"| IK, all 8 branches, per pose | {span(kin['ik'], digits=1)} | {span(kin['peer_ik'], digits=1)} | "
        f"{span(ik_ratio, digits=2)} |",
        f"| FK per pose | {span(kin['fk'], digits=1)} | {span(kin['peer_fk'], digits=1)} | "
        f"{span(fk_ratio, digits=2)} |",
        MARK_END,
    ]
    return lines


def write_section(lines: list[str], begin: str = MARK_BEGIN, end: str = MARK_END) -> None:
    """Put `lines` (which start with `begin` and end with `end`) into bench/RESULTS.md, in place
    of the block between the two marks, or at its end."""
    path = ROOT / "bench" / "RESULTS.md"
    text = path.read_text()
    block = "\n".join(lines)
    if begin in text:
        text = text[: text.index(begin)] + block + text[text.index(end) + len(end) :]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="put the section into bench/RESULTS.md")
    args = parser.parse_args()
    from servoarm.model.robot import Robot

    robot = Robot.load("comau-nj130")
    start = os.getloadavg()[0]
    calls = single_calls(robot)
    kin = kinematics_per_pose(robot)
    lines = section(calls, kin, (start, os.getloadavg()[0]))
    print("\n".join(lines))
    if args.write:
        write_section(lines)
    return 0


if __name__ == "__main__":
    sys.exit(main())
