"""Parallel efficiency of `servoarm sweep` on this machine (issue 9).

    python bench/sweep_bench.py [--runs N] [--repeats R] [--workers W] [--output bench/RESULTS-sweep.md]
    python bench/sweep_bench.py --smoke    # seconds, checks that it runs; writes nothing unless --output

efficiency = serial time of N runs / (W * time of the same N runs on a W-worker local Dask
cluster), W = 2 by default (this machine's cores). The serial time runs servoarm.studies.sweep_runner.run_one
in one process, one run after the other; the cluster time is run_sweep from its call to its
return (connecting, scheduling, every run, writing every Parquet file) on a cluster that is up
and whose workers have imported servoarm. Serial and parallel repeats alternate, so that load
from elsewhere on the machine falls on both. The cold start (a new cluster, as the command makes
one) is timed apart.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
# The LIN job of the example sweep (0.3 m along y at P1, K_v of axis 1 given).
JOB = yaml.safe_load((HERE.parent / "examples" / "sweep-kv-speed.yaml").read_text())["job"]


def make_sweep(folder: Path, runs: int) -> Path:
    """A K_v x path speed grid of about `runs` runs of the issue's LIN job (0.3 m, 1.0-1.7 s simulated)."""
    speeds = [250, 400, 500, 650]
    gains = [10 + 70 * i / max(1, runs // len(speeds) - 1) for i in range(max(1, runs // len(speeds)))]
    path = folder / "bench-sweep.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "format": "servoarm-sweep/1",
                "name": "bench",
                "job": JOB,
                "vary": [{"grid": {"controller.axes.0.K_v": gains, "task.limits.path_speed": speeds}}],
            }
        )
    )
    return path


def serial(sweep) -> tuple[float, float]:
    """Wall and CPU time [s] of the sweep's runs one after the other in this process."""
    from servoarm.studies.sweep_runner import run_one

    wall, cpu = time.perf_counter(), time.process_time()
    records = [run_one(sweep.job(run), str(sweep.folder), sweep.source) for run in sweep.runs]
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    failed = [r["error"] for r in records if r["status"] != "ok"]
    assert not failed, failed[0]
    return wall, cpu


def _cpu_seconds() -> float:
    return time.process_time()


def on_cluster(sweep, client, folder: Path) -> tuple[float, float]:
    """Wall time [s] of run_sweep on the client's cluster, and the CPU time [s] that every
    process of it spent meanwhile (workers, and this one: scheduler and client)."""
    from servoarm.studies.sweep import run_sweep

    workers, mine, wall = client.run(_cpu_seconds), time.process_time(), time.perf_counter()
    outcome = run_sweep(sweep, folder, client.scheduler.address, show_progress=False)
    wall, mine = time.perf_counter() - wall, time.process_time() - mine
    workers = sum(client.run(_cpu_seconds).values()) - sum(workers.values())
    assert outcome.done == len(sweep.runs) and not outcome.lost and not outcome.failed, outcome
    return wall, workers + mine


def wait_until_quiet(limit: float, most_s: float = 600) -> float:
    """Wait (at most most_s) until the 1-minute load average is below `limit`; returns it."""
    start = time.monotonic()
    while os.getloadavg()[0] >= limit and time.monotonic() - start < most_s:
        time.sleep(5)
    return os.getloadavg()[0]


def cold_start(sweep, workers: int, folder: Path) -> float:
    """The whole run_sweep with its own new local cluster, as `servoarm sweep` makes it."""
    from servoarm.studies.sweep import run_sweep

    start = time.perf_counter()
    run_sweep(sweep, folder, workers=workers, show_progress=False)
    return time.perf_counter() - start


def summary(values: list[float], digits: int = 3) -> str:
    return f"{statistics.median(values):.{digits}f} [{min(values):.{digits}f}, {max(values):.{digits}f}]"


def cpu_name() -> str:
    try:
        return next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or "unknown"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=48)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--output", type=Path, help="default bench/RESULTS-sweep.md (with --smoke: none, nothing is written)"
    )
    parser.add_argument(
        "--quiet-below",
        type=float,
        metavar="LOAD",
        help="before each repeat, wait (at most --max-wait s) for a 1-minute load average below LOAD",
    )
    parser.add_argument("--max-wait", type=float, default=600, metavar="S")
    parser.add_argument("--smoke", action="store_true", help="8 runs, 1 repeat (checks that it works)")
    args = parser.parse_args()
    if args.smoke:
        args.runs, args.repeats = 8, 1
    elif args.output is None:
        args.output = HERE / "RESULTS-sweep.md"
    from servoarm.io.files import write_text_atomically
    from servoarm.studies.sweep import read_sweep
    from servoarm.studies.sweep_runner import dask_client, run_one

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sweep = read_sweep(make_sweep(tmp, args.runs))
        run_one(
            sweep.job(sweep.runs[0]), str(sweep.folder), sweep.source
        )  # imports and caches, as a worker's first run
        load_before = os.getloadavg()
        cold = cold_start(sweep, args.workers, tmp / "cold")
        serial_s, serial_cpu, parallel_s, parallel_cpu, loads = [], [], [], [], []
        with dask_client(workers=args.workers) as client:  # the command's own local cluster, kept up
            client.run(run_one, sweep.job(sweep.runs[0]), str(sweep.folder), "warm")
            for i in range(args.repeats):
                if args.quiet_below:
                    wait_until_quiet(args.quiet_below, args.max_wait)
                loads.append(os.getloadavg()[0])
                wall, cpu = serial(sweep)
                serial_s.append(wall), serial_cpu.append(cpu)
                wall, cpu = on_cluster(sweep, client, tmp / f"run{i}")
                parallel_s.append(wall), parallel_cpu.append(cpu)
                print(
                    f"repeat {i + 1} (load {loads[-1]:.2f}): serial {serial_s[-1]:.2f} s, {args.workers} workers "
                    f"{parallel_s[-1]:.2f} s, efficiency {serial_s[-1] / (args.workers * parallel_s[-1]):.1%}, "
                    f"CPU {serial_cpu[-1] / parallel_cpu[-1]:.1%}",
                    file=sys.stderr,
                )
        load_after = os.getloadavg()
    efficiency = [s / (args.workers * p) for s, p in zip(serial_s, parallel_s)]
    cpu_efficiency = [s / p for s, p in zip(serial_cpu, parallel_cpu)]
    per_run = [s / len(sweep.runs) * 1e3 for s in serial_s]
    text = f"""# servoarm sweep: parallel efficiency (issue 9)

- machine: {cpu_name()}, {os.cpu_count()} cores, Linux {platform.release()}, Python {platform.python_version()}
- date: {datetime.datetime.now():%Y-%m-%d %H:%M}
- command: `python bench/sweep_bench.py --runs {args.runs} --repeats {args.repeats} --workers {args.workers}\
{f" --quiet-below {args.quiet_below:g}" if args.quiet_below else ""}`
- workload: {len(sweep.runs)} runs of the issue's LIN job (comau-nj130, 0.3 m at 250-650 mm/s, K_v of axis 1
  from 10 to 80 1/s, 1.0-1.7 s simulated at 125 us with fine interpolation), {args.repeats} repeats, serial and
  cluster alternating; median [min, max]
- load average before / after (1, 5, 15 min): {" ".join(f"{x:.2f}" for x in load_before)} / \
{" ".join(f"{x:.2f}" for x in load_after)}

| measure | value |
|---|---|
| serial, one process [s] | {summary(serial_s)} |
| per run, serial [ms] | {summary(per_run, 1)} |
| on a {args.workers}-worker local cluster, up and warm [s] | {summary(parallel_s)} |
| parallel efficiency = serial / ({args.workers} x cluster) (aim: 85 % or better) | {summary([e * 100 for e in efficiency], 1)} % |
| CPU time: serial / all processes of the cluster meanwhile (what the sweep costs beyond the runs) | {summary([e * 100 for e in cpu_efficiency], 1)} % |
| 1-minute load average at each repeat's start | {" ".join(f"{x:.2f}" for x in loads)} |
| the same runs with a new local cluster, as the command starts one (once) [s] | {cold:.3f} |

The cluster time includes the scheduler, the client and the writing of one Parquet file per run,
all of which share the two cores with the two workers. The wall-time efficiency needs the machine
to itself: work from elsewhere takes cores from the two workers but less from the one serial
process. The CPU-time ratio is hardly touched by that and bounds what the wall-time efficiency
can reach on an idle machine. The load averages count this benchmark's own processes too (about 1
while it runs).
"""
    if args.output is not None:
        write_text_atomically(args.output, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
