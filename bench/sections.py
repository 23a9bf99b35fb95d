"""The sections of bench/RESULTS.md for the comparisons with other tools (issue 8): closed loop,
IK, scaling. Each takes what bench/closed_loop.py or bench/ik_compare.py measured and returns
Markdown lines; every figure is the median of its repeats with [min, max]."""

from __future__ import annotations

import statistics

import numpy as np

from closed_loop import PEER_SUBSTEPS, REFERENCE_SUBSTEPS, TCP_TOLERANCE_M
from ik_compare import NEAR_NOISE_RAD, POSE_TOLERANCE

AIM_PINOCCHIO, AIM_MUJOCO, AIM_STEP_US, AIM_IK = 20.0, 5.0, 1.0, 100.0


def stats(values) -> dict:
    values = list(values)
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def span(values, scale: float = 1.0, digits: int = 0) -> str:
    """median [min, max] of values times scale."""
    s = stats(values)
    return f"{s['median'] * scale:,.{digits}f} [{s['min'] * scale:,.{digits}f}, {s['max'] * scale:,.{digits}f}]"


def verdict(value: float, aim: float, at_least: bool = True) -> str:
    met = value >= aim if at_least else value <= aim
    return f"{'met' if met else 'not met'} ({value:.2f}; aim {'>=' if at_least else '<='} {aim:g})"


def closed_loop_section(loop: dict) -> list[str]:
    s_wall = statistics.median(loop["servoarm"]["wall"])
    step_us = [w / loop["steps"] * 1e6 for w in loop["servoarm"]["wall"]]
    lines = [
        "## Closed loop against other tools (issue 8)",
        "",
        f"The paper's P1 -> P2 LIN at 0.5 m/s as `servoarm paper` runs it (`servoarm.twin.paper.paper_job`): "
        f"comau-nj130, six cascades (current loop equivalent T_Ei, speed PI at T_An = 125 us, position P at "
        f"T_Ax = 4 ms; `consistent` tuning; speed and torque feedforward; speed setpoint interpolated), the rigid "
        f"multi-body model with rotor inertias and gear friction, semi-implicit Euler at 125 us; "
        f"{loop['simulated_s']:g} s simulated "
        f"({loop['targets']:,} targets, {loop['steps']:,} control steps).",
        "",
        "The peers run the same cascade in a Python loop at the same rates (bench/peers.py: numpy over the six "
        "axes, parameters from `servoarm.drives.simulate.axis_cascades`), each on its own dynamics: Pinocchio and MuJoCo "
        "on the URDF that `servoarm.model.urdf` writes, Robotics Toolbox on a DHRobot of the same DH table and inertias; "
        "rotor inertias as armature (MuJoCo `dof_armature`, RTB `Jm`, `G`), servoarm's gear friction law as an "
        "applied torque. servoarm logs every channel every T_An (its default); the peers log only q every T_Ax.",
        "",
        f"Equal accuracy: the reference is servoarm at {REFERENCE_SUBSTEPS} substeps (a {REFERENCE_SUBSTEPS} times "
        f"finer step of the same model); each tool gets the fewest substeps of {list(PEER_SUBSTEPS)} that keep its "
        f"TCP within {TCP_TOLERANCE_M * 1e6:g} um of it at every T_Ax. TCP by servoarm's FK of each tool's joints.",
        "",
        "| tool | substeps | wall per run [s] | simulated s per wall s | TCP to reference [um] | TCP to servoarm [um] "
        "| servoarm faster by |",
        "|---|---|---|---|---|---|---|",
        f"| servoarm (C++) | 1 | {span(loop['servoarm']['wall'], digits=4)} | "
        f"{span([loop['simulated_s'] / w for w in loop['servoarm']['wall']], digits=1)} | "
        f"{loop['servoarm']['tcp_to_reference_m'] * 1e6:.3f} | 0 | 1 |",
    ]
    ratios = {}
    for key, peer in loop["peers"].items():
        if "missing" in peer:
            lines.append(f"| {peer['name']} | {peer['missing']} | | | | | |")
            continue
        ratios[key] = statistics.median(peer["wall"]) / s_wall
        lines.append(
            f"| {peer['name']} {peer['version']} | {peer['substeps']} | {span(peer['wall'], digits=3)} | "
            f"{span([loop['simulated_s'] / w for w in peer['wall']], digits=2)} | "
            f"{peer['tcp_to_reference_m'] * 1e6:.3f} | {peer['tcp_to_servoarm_m'] * 1e6:.2g} | "
            f"{ratios[key]:.1f} |"
        )
    aba = statistics.median(loop["aba_us"])
    step = statistics.median(step_us)

    def per(key: str) -> str:
        return f"{step / statistics.median(loop[key]):.2f} | {min(step_us) / min(loop[key]):.2f}"

    lines += [
        "",
        "Each forward dynamics figure is timed right after a servoarm run, 20,000 calls in a loop; servoarm's is "
        "its own ABA of the six-joint chain (cpp/include/servoarm/chain_dynamics.hpp, tested against "
        "pinocchio::aba to 1e-12).",
        "",
        "| one control step, measured in this run [us] | value | control step / it (medians) | (fastest) |",
        "|---|---|---|---|",
        f"| one control step of servoarm, all six axes (wall per run / control steps) | "
        f"{span(step_us, digits=2)} | 1 | 1 |",
        f"| the link-side forward dynamics, the chain's ABA (C++, `_core.time_forward_dynamics`) | "
        f"{span(loop['aba_us'], digits=2)} | {per('aba_us')} |",
        f"| the motor-side forward dynamics: the chain's ABA with armature and the gear friction (C++) | "
        f"{span(loop['fd_motor_us'], digits=2)} | {per('fd_motor_us')} |",
        f"| one `pinocchio.aba` call from Python (the least a Python loop pays per step) | "
        f"{span(loop['python_aba_us'], digits=2)} | {per('python_aba_us')} |",
        "",
        "Aims:",
        "",
    ]
    for key, aim in (("pinocchio", AIM_PINOCCHIO), ("mujoco", AIM_MUJOCO)):
        name = loop["peers"].get(key, {}).get("name", key)
        lines.append(
            f"- closed loop faster than {name}: "
            + (verdict(ratios[key], aim) if key in ratios else "not measured (not installed)")
        )
    lines.append(
        f"- one control step [us] (issue 14): {verdict(step, AIM_STEP_US, at_least=False)}; "
        f"fastest run: {min(step_us):.2f}"
    )
    if "rtb" in ratios:
        lines.append(f"- Robotics Toolbox for Python (no aim): servoarm faster by {ratios['rtb']:.1f}")
    if "pinocchio" in ratios:
        per_step = statistics.median(loop["peers"]["pinocchio"]["wall"]) / loop["steps"] * 1e6
        python_aba = statistics.median(loop["python_aba_us"])
        lines += [
            "",
            f"Why: the Pinocchio peer's Python loop costs {per_step:.1f} us per control step, of which "
            f"{python_aba:.1f} us are the `pinocchio.aba` call itself (Pinocchio's bindings add little to "
            f"the C++ call) and the rest is the cascade and the Euler step in numpy. A servoarm step costs "
            f"{step:.2f} us ({step / aba:.2f} of its link-side forward dynamics, {aba:.2f} us); "
            f"{AIM_PINOCCHIO:g} times would need a servoarm step of {per_step / AIM_PINOCCHIO:.2f} us.",
        ]
    lines += [
        "",
        "Robotics Toolbox for Python 1.5.0 installs from wheels on Python 3.11 and runs here (DHRobot.accel: "
        "Walker-Orin method 1 on its C `rne`, seven RNEA calls per step). It is not in the `test` extra: it "
        "pulls in about 20 packages, among them rtb-data (147 MB of meshes), GitPython and ROS tooling "
        "(rospkg, catkin-pkg, xacro); the full run uses it when it is installed "
        "(`pip install roboticstoolbox-python`), the smoke run reports it as not installed otherwise.",
    ]
    return lines


def ik_section(ik: dict) -> list[str]:
    rows = [r for r in ik["rows"] if "rate" in r]
    # Ratios by the median time per pose (robust against a disturbance within a part), the batch by its rate.
    servoarm = {r["seed"]: r["median_s"] for r in rows if r["key"] == "servoarm"}
    batch = {r["seed"]: 1.0 / stats(r["rate"])["median"] for r in rows if r["key"] == "servoarm_batch"}
    lines = [
        "## IK against other solvers (issue 8)",
        "",
        f"comau-nj130, {ik['n']:,} TCP poses of random joint vectors inside the limits, the same for every solver. "
        f"Seeds: near = the joints the pose came from plus uniform noise of +-{NEAR_NOISE_RAD:g} rad (tracking a "
        f"path, the last answer as the seed); far = the zero joints (no prior). One pose per call, in a Python loop "
        f"(servoarm's batch form last), in {len(rows[0]['rate'])} rounds of one part of the poses per solver "
        f"(the batch: all poses per round); poses per second per part, and the ratios by the median time per pose. "
        f"Failure: no answer, or an answer off the pose by more than {POSE_TOLERANCE:g} m or rad or outside the "
        f"joint limits. How each is called: bench/ik_peers.py.",
        "",
        "| solver | seed | poses/s | median per pose [us] | no answer | off the pose | outside the limits "
        "| failure rate | Robot.ik faster by | ik_batch faster by |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in ik["rows"]:
        if "missing" in r:
            lines.append(f"| {r['name']} | | {r['missing']} | | | | | | | |")
            continue
        rate = stats(r["rate"])["median"]
        per_pose = f"{r['median_s'] * 1e6:,.1f}" if "median_s" in r else f"{1e6 / rate:,.2f} (batch)"
        fails = r["no_answer"] + r["off_pose"] + r["outside_limits"]
        ratios = (
            ("", "")
            if r["key"].startswith("servoarm")
            else (f"{r['median_s'] / servoarm[r['seed']]:.1f}", f"{r['median_s'] / batch[r['seed']]:.0f}")
        )
        lines.append(
            f"| {r['name']} | {r['seed']} | {span(r['rate'])} | {per_pose} | {r['no_answer']} | "
            f"{r['off_pose']} | {r['outside_limits']} | {fails / r['n']:.1%} | {ratios[0]} | {ratios[1]} |"
        )
    lines += [
        "",
        "Notes: RTB's `ik_LM` is called with `tool=np.eye(4)`: with its default (the robot's tool) it "
        "applies the DHRobot's tool twice (its ETS already ends with it), so for the NJ130's TCP (DH frame 6 "
        "turned by 180 deg about z) it returns theta6 off by pi with success=True. ikpy reports no failure; "
        "its far-seed misses are local minima off the pose. The Pinocchio loop has no joint limits: from "
        "far seeds it often reaches the pose on a branch outside the NJ130's range.",
    ]
    numeric = [r for r in rows if r["key"] in ("rtb", "ikpy", "pinocchio")]
    lines += ["", f"Aim: IK at least {AIM_IK:g} times faster than the numeric solvers (RTB, ikpy, Pinocchio DLS):", ""]
    for form, best in (("one pose per call (Robot.ik)", servoarm), ("batch (Robot.ik_batch)", batch)):
        worst = min((r["median_s"] / best[r["seed"]], r["name"], r["seed"]) for r in numeric) if numeric else None
        lines.append(
            f"- {form}: "
            + (
                "no numeric solver installed"
                if worst is None
                else f"{verdict(worst[0], AIM_IK)} against the fastest, {worst[1]} ({worst[2]} seed)"
            )
        )
    return lines


def scaling_section(scale: dict, memory: list[dict]) -> list[str]:
    lengths = np.array([r["simulated_s"] for r in scale["length"]], float)
    walls = np.array([statistics.median(r["wall"]) for r in scale["length"]])
    slope, intercept = np.polyfit(lengths, walls, 1)
    off = np.abs(walls - (slope * lengths + intercept)) / walls
    per_second = walls / lengths
    spread = (per_second.max() - per_second.min()) / np.median(per_second)
    fastest = np.array([min(r["wall"]) for r in scale["length"]]) / lengths
    spread_fastest = (fastest.max() - fastest.min()) / np.median(fastest)
    lines = [
        "## Scaling of servoarm's closed loop (issue 8)",
        "",
        "The paper job's targets forth and back (reversed in time), cut to the length; default log (every T_An).",
        "",
        "| simulated [s] | wall [s] | wall per simulated second [ms] |",
        "|---|---|---|",
        *(
            f"| {r['simulated_s']:g} | {span(r['wall'], digits=4)} | "
            f"{span([w / r['simulated_s'] for w in r['wall']], scale=1e3, digits=2)} |"
            for r in scale["length"]
        ),
        "",
        f"Least-squares line through the medians: wall = {slope * 1e3:.3f} ms per simulated s "
        f"{intercept * 1e3:+.2f} ms, the medians within {off.max():.1%} of it. The cost per simulated second varies "
        f"by {spread:.0%} (medians) and {spread_fastest:.0%} (fastest runs) over a {lengths.max() / lengths.min():g} "
        f"times longer job (linear within 20%, judged by the fastest runs, the least disturbed: "
        f"{'yes' if spread_fastest < 0.2 else 'no'}).",
        "",
        f"Against the log rate, on {scale['log_length_s']:g} s:",
        "",
        "| log_every | logged every [ms] | rows | wall [s] | wall / wall at the sparsest log |",
        "|---|---|---|---|---|",
    ]
    sparsest = statistics.median(scale["log"][-1]["wall"])
    for r in scale["log"]:
        lines.append(
            f"| {r['log_every']} | {r['period_s'] * 1e3:g} | {r['rows']:,} | {span(r['wall'], digits=4)} | "
            f"{statistics.median(r['wall']) / sparsest:.2f} |"
        )
    lines += [
        "",
        "Peak memory of one run, each in a fresh process after a short warm-up run: the resident set before "
        "(VmRSS, with the peak VmHWM reset to it) and the peak during the run (VmHWM):",
        "",
        "| simulated [s] | log_every | rows | log arrays [MB] | resident before the run [MB] | peak during it [MB] | "
        "growth / log |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in memory:
        growth = m["peak_during"] - m["resident_before"]
        lines.append(
            f"| {m['simulated_s']:g} | {m['log_every']} | {m['rows']:,} | {m['log_bytes'] / 1e6:.1f} | "
            f"{m['resident_before'] / 1e6:.1f} | {m['peak_during'] / 1e6:.1f} | "
            f"{growth / m['log_bytes']:.2f} |"
        )
    return lines
