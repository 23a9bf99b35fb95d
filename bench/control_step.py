"""One control step of servoarm's closed loop against its forward dynamics and against the
Python loops on Pinocchio and MuJoCo (issue 14, item 1), measured interleaved in one run.

    .venv/bin/python bench/control_step.py            # prints the Markdown section
    .venv/bin/python bench/control_step.py --write    # and puts it into bench/RESULTS.md

The workload is the paper's P1 -> P2 job as bench/closed_loop.py runs it (paper_job); a control
step is the wall time of a run over its number of current-controller samples. Each round runs
servoarm with its default log (every channel every T_An), with one log row per T_Ax
(log_every = 32), times the forward dynamics in C++ and `pinocchio.aba` from Python, and runs
each peer once at the fewest substeps that keep its TCP within 1 um of servoarm's reference
(bench/closed_loop.py: accurate_substeps), so that a disturbance of the shared machine falls on
all alike; every ratio is taken within its round.
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import closed_loop  # noqa: E402
import peers  # noqa: E402
from run import machine  # noqa: E402
from sections import span, verdict  # noqa: E402
from speed import write_section  # noqa: E402

ROUNDS = 15
SPARSE_LOG = 32  # log_every: one row per T_Ax
AIM_STEP_US, AIM_PEERS = 1.0, 20.0
MARK_BEGIN, MARK_END = "<!-- control_step.py: begin -->", "<!-- control_step.py: end -->"


def measure(robot, rounds: int, seconds: float | None = None) -> dict:
    """Per round: the control step [us] with the default and the sparse log, the forward dynamics
    [us per call] (C++: link side, motor side with friction; Python: pinocchio.aba), and each
    peer's wall per run over servoarm's with the default log; on the first `seconds` [s] of the
    job only, if given (the smoke run)."""
    from servoarm import _core

    job = closed_loop.paper_job(robot)
    if seconds is not None:
        job = job.cut(seconds, 0.0)
    per_log = round(robot.dynamics.sample_times.position / robot.dynamics.sample_times.speed)
    reference = job.run(substeps=closed_loop.REFERENCE_SUBSTEPS, log_every=per_log).q
    cascade = job.for_peers()
    steps = cascade.ticks()
    plants = {name: peers.build_peer(peers.PLANTS[name], robot) for name in ("pinocchio", "mujoco")}
    substeps = {}
    for name, plant in plants.items():
        substeps[name], _ = closed_loop.accurate_substeps(plant, cascade, robot, reference)
    dyn = robot.dynamics.workspace()
    q, v, tau = job.q[len(job.q) // 2], job.v[len(job.v) // 2], np.ones(6)
    out = {
        "steps": steps,
        "simulated_s": job.simulated_s(),
        "substeps": substeps,
        "names": {name: f"{plant.name} {closed_loop.plant_version(name)}" for name, plant in plants.items()},
        **{key: [] for key in ("step", "step_sparse", "fd", "fd_motor", "python_aba", "pinocchio", "mujoco")},
    }
    job.run()  # warm-up
    for _ in range(rounds):
        wall = closed_loop.timed(job.run, 1)[0][0]
        out["step"].append(wall / steps * 1e6)
        out["step_sparse"].append(closed_loop.timed(lambda: job.run(log_every=SPARSE_LOG), 1)[0][0] / steps * 1e6)
        out["fd"].append(_core.time_forward_dynamics(dyn, q, v, tau, 20000) * 1e6)
        out["fd_motor"].append(_core.time_forward_dynamics_motor(dyn, q, v, tau, 20000) * 1e6)
        out["python_aba"].append(closed_loop.python_aba_us(robot, q, v, 20000))
        for name, plant in plants.items():
            peer_wall = closed_loop.timed(lambda: peers.run_cascade(plant, cascade, substeps[name]), 1)[0][0]
            out[name].append(peer_wall / wall)
    return out


def section(m: dict, load: tuple[float, float]) -> list[str]:
    step = float(np.median(m["step"]))
    peer_substeps = ", ".join(f"{m['names'][key]}: {n}" for key, n in m["substeps"].items())
    lines = [
        MARK_BEGIN,
        "## One control step (issue 14, item 1)",
        "",
        f"- machine: {machine()}; date: {datetime.datetime.now():%Y-%m-%d %H:%M}; load average (1 min) at the "
        f"start and the end: {load[0]:.2f}, {load[1]:.2f} (absolute times vary with the load of "
        "the machine; the ratios are taken within each round)",
        "- command: `.venv/bin/python bench/control_step.py --write` (bench/control_step.py; also part of `make bench`)",
        "",
        f"The paper's P1 -> P2 job as `servoarm paper` runs it (comau-nj130, {m['simulated_s']:g} s simulated, "
        f"{m['steps']:,} control steps of T_Ai = 125 us, semi-implicit Euler, one forward dynamics per step), "
        f"{len(m['step'])} interleaved rounds; median [min, max]. servoarm's forward dynamics is its own ABA of the "
        "six-joint chain (cpp/include/servoarm/chain_dynamics.hpp, tests: pinocchio::aba within 1e-12); the "
        "peers run the same cascade in a Python loop on their own dynamics (bench/peers.py), each at the fewest "
        f"substeps that keep its TCP within 1 um of the reference ({peer_substeps}).",
        "",
        "| measure | per call or step [us] | one control step / it |",
        "|---|---|---|",
        f"| one control step, default log (every channel every T_An) | {span(m['step'], digits=2)} | 1 |",
        f"| one control step, log every T_Ax (log_every = {SPARSE_LOG}) | {span(m['step_sparse'], digits=2)} | "
        f"{step / np.median(m['step_sparse']):.2f} |",
    ]
    for key, name in (
        ("fd", "link-side forward dynamics (C++, `_core.time_forward_dynamics`)"),
        ("fd_motor", "motor-side forward dynamics: with the rotors and the gear friction (C++)"),
        ("python_aba", "one `pinocchio.aba` from Python (the least a Python loop pays per step)"),
    ):
        lines.append(f"| {name} | {span(m[key], digits=2)} | {step / np.median(m[key]):.2f} |")
    lines += ["", "| closed loop, the same job | wall per run / servoarm's, same round |", "|---|---|"]
    for key in ("pinocchio", "mujoco"):
        lines.append(f"| {m['names'][key]} (Python loop) | {span(m[key], digits=1)} |")
    lines += [
        "",
        "Aims:",
        "",
        f"- one control step with the default log: {verdict(step, AIM_STEP_US, at_least=False)} us; "
        f"fastest round {min(m['step']):.2f} us",
        *(
            f"- closed loop faster than {m['names'][key]}: {verdict(float(np.median(m[key])), AIM_PEERS)}"
            for key in ("pinocchio", "mujoco")
        ),
        MARK_END,
    ]
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="put the section into bench/RESULTS.md")
    parser.add_argument("--rounds", type=int, default=ROUNDS, help=f"interleaved rounds (default {ROUNDS})")
    args = parser.parse_args()
    from servoarm.model.robot import Robot

    start = os.getloadavg()[0]
    m = measure(Robot.load("comau-nj130"), args.rounds)
    lines = section(m, (start, os.getloadavg()[0]))
    print("\n".join(lines))
    if args.write:
        write_section(lines, MARK_BEGIN, MARK_END)
    return 0


if __name__ == "__main__":
    sys.exit(main())
