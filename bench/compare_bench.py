"""Time and memory of `servoarm compare` with many measured rows (issue 19, item 1).

    python bench/compare_bench.py [--rows 15238 1000000] [--output bench/RESULTS-compare.md]

The run: a 300 mm LIN of the NJ130, then `settle_time: 60` with `log_every: 40` (12,191 log
samples, most of them at rest). The measurement: the run's TCP at the given numbers of equally
spaced times with 50 um of noise per axis, as a CSV in mm. Each comparison is its own process
(`servoarm compare`, all outputs: compare.json, comparison.csv, comparison.png); its wall time,
CPU time and peak resident memory (getrusage in that process) are reported.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SCRIPT = str(Path(sys.executable).with_name("servoarm"))
JOB = """format: servoarm-job/1
name: lin300-settle60
robot: comau-nj130
task:
  units: {length: mm, angle: deg}
  angle_set: paper
  start: {pose: [1397.5, 0, 1346.9, 0, 90, 0], config: [-1, -1, 1]}
  moves:
    - {type: lin, to: [1397.5, 300, 1346.9, 0, 90, 0]}
simulation: {velocity_feedforward: 1, torque_feedforward: 1, settle_time: 60, log_every: 40}
output: {formats: [parquet], plots: false, report: false}
"""


def measured_csv(run: Path, rows: int, path: Path) -> None:
    import pyarrow.parquet as pq

    table = pq.read_table(run / "timeseries.parquet")
    t = table.column("t_s").to_numpy()
    tcp = np.stack([table.column(f"{n}_actual_m").to_numpy() for n in "xyz"], axis=1)
    tm = np.linspace(t[0], t[-1], rows)
    points = np.stack([np.interp(tm, t, tcp[:, i]) for i in range(3)], axis=1)
    points += np.random.default_rng(0).normal(size=points.shape) * 5e-5
    np.savetxt(
        path, np.column_stack([tm, points * 1e3]), delimiter=",", header="t_s,x_mm,y_mm,z_mm", comments="", fmt="%.6f"
    )


BEFORE = (
    "Before (the nearest point by every vertex within the nearest distance plus the longest segment, "
    "up to commit 938a39a), on this workload: 2,000 rows took 47 million candidate pairs, over 2.3 GB and "
    "a MemoryError at a 4 GB address-space limit after 18 s; the issue measured 3.9 GB for 15,238 rows and "
    "24 GB (killed) for 1,000,000."
)


# The command in a Python that reports its own peak resident memory [kB] as its last line.
_REPORTING = (
    "import resource, sys; from servoarm.cli.main import main; code = main(sys.argv[1:]); "
    "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr); sys.exit(code)"
)


def timed(argv) -> dict:
    """Wall time, CPU time and peak resident memory of `servoarm ARGV` in a process of its own."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _REPORTING, *argv], check=True, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return {
        "wall_s": wall,
        "cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
        "peak_rss_mb": int(proc.stderr.split()[-1]) / 1024,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, nargs="+", default=[15238, 1_000_000])
    parser.add_argument("--output", help="markdown file for the results (default: print them)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "job.yaml").write_text(JOB)
        subprocess.run([SCRIPT, "run", str(tmp / "job.yaml"), "--out", str(tmp / "run"), "--quiet"], check=True)
        lines = [
            "# servoarm compare: time and memory with many measured rows (issue 19)",
            "",
            f"- machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
            f"Python {platform.python_version()}",
            f"- date: {datetime.datetime.now():%Y-%m-%d %H:%M}; load average (1 min) at the start: "
            f"{os.getloadavg()[0]:.2f}",
            "- command: `python bench/compare_bench.py " + " ".join(sys.argv[1:]) + "`",
            "- workload: see the docstring of bench/compare_bench.py (peak RSS includes Python, numpy, "
            "scipy, pyarrow and matplotlib, about 180 MB)",
            "",
            "| measured rows | wall [s] | CPU [s] | peak RSS [MB] |",
            "|---|---|---|---|",
        ]
        for rows in args.rows:
            measured_csv(tmp / "run", rows, tmp / "m.csv")
            r = timed(["compare", str(tmp / "run"), str(tmp / "m.csv"), "--out", str(tmp / "cmp"), "--quiet"])
            lines.append(f"| {rows:,} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | {r['peak_rss_mb']:.0f} |")
    text = "\n".join(lines + ["", BEFORE]) + "\n"
    if args.output:
        Path(args.output).write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
