"""The elastic closed loop against the rigid one (issue 15), each workload's two runs with the same
controllers, timed in the same run, alternating, so that a disturbance of the shared machine falls
on both:

- the paper's P1 -> P2 job (as `servoarm paper` runs it) on comau-nj130, rigid as bundled and with
  springs of the order of robots of its class on every joint (ESTIMATE, below);
- the KUKA KR300 R2500 ultra as bundled (published stiffness and backlash on all six axes, link
  encoders on axes 1-3) swinging every axis, and its rigid twin (the file without the elasticity
  blocks, at the fewest substeps its friction check allows).

    python bench/elastic.py              # measures and replaces its section in bench/RESULTS.md
                                         # (make bench measures it too, with everything else)
    python bench/elastic.py --smoke      # short runs, prints the section, writes nothing

Aims (on the NJ130 job, whose two runs take the same step): the elastic closed loop at least 40
times faster than real time, its control step at most twice the rigid one. Units: s; a control
step is one T_Ai of all six axes.
"""

from __future__ import annotations

import argparse
import datetime
import os
import re
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from run import machine, write_atomically
from sections import span, verdict

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "RESULTS.md"
HEADING = "## Elastic joints (issue 15)"
AIM_REAL_TIME, AIM_STEP_RATIO = 40.0, 2.0
# ESTIMATE for the NJ130: joint stiffness [Nm/rad] of the order of 100-kg-class robots (the KR300's
# published 4-8e6 on axes 1-3, softer wrists) and damping [Nm s/rad] of about half the critical
# damping of each joint's motor-link pair.
NJ130_SPRINGS = [
    {"stiffness": c, "damping": d} for c, d in zip([5e6, 5e6, 3e6, 2e4, 2e4, 2e4], [2e4, 1.6e4, 8e3, 80.0, 70.0, 28.0])
]
KR300_HOME = np.radians([0.0, -90.0, 90.0, 0.0, 0.0, 0.0])  # its start pose in DH angles (data/kuka-kr300)


def with_drives(robot, elasticity):
    """The robot with every drive's elasticity block replaced by elasticity[j] (None: rigid, motor
    encoder)."""
    from servoarm.model.robot import Robot
    from servoarm.model.robotfile import RobotSpec

    data = robot.spec.model_dump(exclude_none=True)
    for drive, block in zip(data["dynamics"]["drives"], elasticity):
        drive.pop("elasticity", None)
        drive["feedback"] = drive["feedback"] if block else "motor"
        if block:
            drive["elasticity"] = block
    return Robot(RobotSpec.model_validate(data), robot.source)


def kr300_swing(robot, seconds: float):
    """Joint targets (q, v, a) at T_Ax [rad, rad/s, rad/s^2]: from KR300_HOME every axis swings by
    0.3 rad and back, one cosine period over `seconds`."""
    t = np.arange(0.0, seconds + 1e-12, robot.dynamics.sample_times.position)[:, None]
    w = 2 * np.pi / seconds
    amplitude = 0.15 * np.ones(6)
    return (
        KR300_HOME + amplitude * (1 - np.cos(w * t)),
        amplitude * w * np.sin(w * t),
        amplitude * w**2 * np.cos(w * t),
    )


def workloads(short: bool) -> dict:
    """name -> (elastic robot, rigid robot, controllers, q, v, a, options)."""
    from dataclasses import replace

    from servoarm.drives.simulate import SimulationOptions
    from servoarm.drives.tuning import tune_robot
    from servoarm.model.robot import Robot
    from servoarm.twin.paper import paper_job

    nj130 = Robot.load("comau-nj130")
    job = paper_job(nj130)
    plan = job.plan()
    n = 251 if short else len(plan.q)
    nj130_options = job.options if not short else replace(job.options, settle_time=0.0)
    kr300 = Robot.load("kuka-kr300-r2500-ultra")
    kr300_rigid = with_drives(kr300, [None] * 6)
    q, v, a = kr300_swing(kr300, 1.0 if short else 4.0)
    return {
        "comau-nj130, paper job": (
            with_drives(nj130, NJ130_SPRINGS),
            nj130,
            job.controllers,
            plan.q[:n],
            plan.qd[:n],
            plan.qdd[:n],
            nj130_options,
        ),
        "kuka-kr300-r2500-ultra, swing": (
            kr300,
            kr300_rigid,
            tune_robot(kr300_rigid, "consistent"),
            q,
            v,
            a,
            SimulationOptions(velocity_feedforward=1.0, torque_feedforward=1.0, settle_time=0.5),
        ),
    }


def fewest_substeps(run, options):
    """The fewest substeps (1..8) with which `run(options)` is not refused, and its result."""
    from dataclasses import replace

    from servoarm.io.errors import ServoarmError

    for substeps in range(1, 9):
        try:
            return substeps, run(replace(options, substeps=substeps))
        except ServoarmError:
            if substeps == 8:
                raise
    raise AssertionError("unreachable")


def measure(repeats: int, short: bool) -> dict:
    """Wall-clock seconds per run of each workload's elastic robot and rigid twin, alternating."""
    from dataclasses import replace

    from servoarm.drives.simulate import simulate

    out = {}
    for name, (elastic, rigid, controllers, q, v, a, options) in workloads(short).items():

        def run(robot, opts):
            return simulate(robot, controllers, q, opts, v_targets=v, a_targets=a)

        substeps, rigid_result = fewest_substeps(lambda opts: run(rigid, opts), options)
        rigid_options = replace(options, substeps=substeps)
        elastic_result = run(elastic, options)
        runs = {"elastic": lambda: run(elastic, options), "rigid": lambda: run(rigid, rigid_options)}
        m = {}
        for side, result in (("elastic", elastic_result), ("rigid", rigid_result)):
            m[side] = {
                "wall": [],
                "substeps": result.substeps,
                "steps": len(result.t) - 1,
                "simulated_s": float(result.t[-1]),
                "max_following_error": float(np.abs(result.following_error).max()),
            }
        m["elastic"]["max_deflection"] = np.abs(elastic_result.motor_angle - elastic_result.q).max(axis=0).tolist()
        for _ in range(repeats):
            for side, fn in runs.items():
                t0 = time.perf_counter()
                fn()
                m[side]["wall"].append(time.perf_counter() - t0)
        out[name] = m
    return out


def section(measured: dict, load: tuple) -> list[str]:
    """The Markdown lines of the section, from what `measure` returned."""
    lines = [
        HEADING,
        "",
        f"- machine: {machine()}",
        f"- date: {datetime.datetime.now().strftime('%Y-%m-%d %H:%M')}; load average (1 min) at the start and the "
        f"end: {load[0]:.2f}, {load[1]:.2f}",
        "- command: `.venv/bin/python bench/elastic.py` (bench/elastic.py)",
        "",
        "Each workload's elastic robot against its rigid twin with the same controllers, semi-implicit Euler at "
        "T_Ai = 125 us; the substeps the simulator chose (elastic) or the fewest the rigid twin's friction check "
        "allows. comau-nj130: the paper's P1 -> P2 job as `servoarm paper` runs it, with springs on every joint "
        "(ESTIMATE: stiffness 5e6, 5e6, 3e6, 2e4, 2e4, 2e4 Nm/rad, about half the critical damping). "
        "kuka-kr300-r2500-ultra as bundled: every axis swings by 0.3 rad and back in one cosine period from its "
        "home pose, then 0.5 s to settle (`consistent` tuning of the rigid twin, speed and torque feedforward). "
        "Runs alternate; median [min, max]; the step ratio is taken run by run within a round.",
        "",
        "| workload | run | substeps per T_Ai | wall per run [s] | simulated s per wall s | one control step [us] | "
        "elastic step / rigid step |",
        "|---|---|---|---|---|---|---|",
    ]
    notes, verdicts = [], []
    for name, m in measured.items():
        step_us = {side: [w / x["steps"] * 1e6 for w in x["wall"]] for side, x in m.items()}
        real_time = {side: [x["simulated_s"] / w for w in x["wall"]] for side, x in m.items()}
        ratios = [e / r for e, r in zip(step_us["elastic"], step_us["rigid"])]
        for side in ("elastic", "rigid"):
            x = m[side]
            lines.append(
                f"| {name} ({x['simulated_s']:.2f} s) | {side} | {x['substeps']} | {span(x['wall'], digits=4)} | "
                f"{span(real_time[side], digits=1)} | {span(step_us[side], digits=2)} | "
                f"{span(ratios, digits=2) if side == 'elastic' else ''} |"
            )
        e = m["elastic"]
        notes.append(
            f"- {name}: largest deflection theta - q per axis [urad] "
            f"{', '.join(f'{1e6 * x:.1f}' for x in e['max_deflection'])}; largest following error "
            f"elastic {e['max_following_error'] * 1e3:.3f} mrad, rigid "
            f"{m['rigid']['max_following_error'] * 1e3:.3f} mrad"
        )
        if name.startswith("comau-nj130"):
            verdicts += [
                f"- elastic closed loop faster than real time (comau-nj130): "
                f"{verdict(statistics.median(real_time['elastic']), AIM_REAL_TIME, True)}",
                f"- elastic control step over the rigid one (comau-nj130): "
                f"{verdict(statistics.median(ratios), AIM_STEP_RATIO, False)}",
            ]
        else:
            verdicts.append(
                f"- {name.split(',')[0]} (no aim): elastic "
                f"{statistics.median(real_time['elastic']):.1f} times faster than real time"
            )
    return [*lines, "", *notes, "", "Aims:", "", *verdicts]


def replace_section(text: str, lines: list[str]) -> str:
    """`text` (RESULTS.md) with its elastic section replaced by `lines`, or them appended."""
    new = "\n".join(lines) + "\n"
    pattern = re.compile(rf"^{re.escape(HEADING)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        return pattern.sub(lambda _: new + "\n", text, count=1).rstrip("\n") + "\n"
    return text.rstrip("\n") + "\n\n" + new


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="short runs, two of each; writes nothing")
    args = parser.parse_args()
    load_start = os.getloadavg()[0]
    measured = measure(2 if args.smoke else 11, args.smoke)
    lines = section(measured, (load_start, os.getloadavg()[0]))
    print("\n".join(lines))
    if not args.smoke:
        write_atomically(RESULTS, replace_section(RESULTS.read_text(), lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
