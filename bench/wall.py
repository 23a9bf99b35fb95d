"""Wall times of whole commands, as a user meets them (issue 14's aims): `servoarm fk`,
`servoarm run examples/jobs/lin-circ.yaml --out DIR` and `servoarm paper --out DIR`, each a fresh
process of the installed console script, end to end (interpreter start, imports, the work, the
files written).

    .venv/bin/python bench/wall.py            # prints the Markdown section
    .venv/bin/python bench/wall.py --write    # and puts it into bench/RESULTS.md

The commands run in rounds, one of each per round, so a disturbance of the shared machine falls
on all of them alike; the load average is read before and after every round.
"""

from __future__ import annotations

import argparse
import datetime
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run import ROOT, machine  # noqa: E402
from sections import span  # noqa: E402
from speed import write_section  # noqa: E402

MARK_BEGIN, MARK_END = "<!-- wall.py: begin -->", "<!-- wall.py: end -->"
SERVOARM = Path(sys.executable).with_name("servoarm")
# (what, the command line, aim [s] or None); {out} is a fresh folder per run.
COMMANDS = (
    ("`servoarm fk comau-nj130 0 0 0 0 0 0`", [SERVOARM, "fk", "comau-nj130", "0", "0", "0", "0", "0", "0"], 0.3),
    (
        "`servoarm run examples/jobs/lin-circ.yaml --out DIR`",
        [SERVOARM, "run", str(ROOT / "examples" / "jobs" / "lin-circ.yaml"), "--out", "{out}", "--quiet"],
        1.5,
    ),
    ("`servoarm paper --out DIR`", [SERVOARM, "paper", "--out", "{out}"], 10.0),
    # The peer of fk in the same rounds: the interpreter importing only the libraries that any
    # command reading a robot file needs (numpy, pydantic's models, PyYAML), and doing nothing.
    (
        "peer: `python -c 'import numpy, yaml; from pydantic import BaseModel, Field'`",
        [sys.executable, "-c", "import numpy, yaml; from pydantic import BaseModel, Field"],
        None,
    ),
)


def cpu_of_children() -> float:
    """CPU time [s] (user and system) of the finished child processes so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def wall_times(rounds: int) -> tuple[dict[str, list[float]], dict[str, list[float]], list[float]]:
    """Wall and CPU time [s] of every command in every round, and the 1-minute load averages seen."""
    times = {name: [] for name, _, _ in COMMANDS}
    cpu = {name: [] for name, _, _ in COMMANDS}
    loads = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as scratch:
        for r in range(rounds):
            for k, (name, args, _) in enumerate(COMMANDS):
                out = Path(scratch) / f"{k}-{r}"
                start, start_cpu = time.perf_counter(), cpu_of_children()
                subprocess.run([str(a).format(out=out) for a in args], check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
                times[name].append(time.perf_counter() - start)
                cpu[name].append(cpu_of_children() - start_cpu)
            loads.append(os.getloadavg()[0])
    return times, cpu, loads


def section(times: dict[str, list[float]], cpu: dict[str, list[float]], loads: list[float], rounds: int) -> list[str]:
    lines = [
        MARK_BEGIN,
        "## Whole commands, wall time (issue 14)",
        "",
        f"- machine: {machine()}; date: {datetime.datetime.now():%Y-%m-%d %H:%M}; load average (1 min) over "
        f"the rounds: median {statistics.median(loads):.2f} [{min(loads):.2f}, {max(loads):.2f}] on "
        f"{os.cpu_count()} cores. The machine is shared with other agents that build and test at the same "
        "time: a load above the core count stretches every wall time here.",
        "- command: `.venv/bin/python bench/wall.py --write`",
        "",
        f"Each command a fresh process of the installed console script, end to end (interpreter, imports, work, "
        f"files); {rounds} rounds, one run of each command per round; median [min, max]. CPU: user and system "
        "time of the process and its children (`run` draws its figures in a second process). The peer, in the "
        "same rounds: the interpreter importing only numpy, PyYAML and pydantic's models, the floor under any "
        "command that reads a robot file (the machine's speed drifts through the day; this row says by how much).",
        "",
        "| command | wall [s] | CPU [s] | aim, wall [s] | median wall within the aim |",
        "|---|---|---|---|---|",
    ]
    for name, _, aim in COMMANDS:
        t = times[name]
        verdict = "" if aim is None else ("yes" if statistics.median(t) <= aim else "no")
        lines.append(
            f"| {name} | {span(t, digits=2)} | {span(cpu[name], digits=2)} | {'' if aim is None else f'{aim:g}'} | "
            f"{verdict} |"
        )
    lines.append(MARK_END)
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7, help="rounds of all commands (default 7)")
    parser.add_argument("--write", action="store_true", help="put the section into bench/RESULTS.md")
    args = parser.parse_args()
    times, cpu, loads = wall_times(args.rounds)
    lines = section(times, cpu, loads, args.rounds)
    print("\n".join(lines))
    if args.write:
        write_section(lines, MARK_BEGIN, MARK_END)
    return 0


if __name__ == "__main__":
    sys.exit(main())
