"""Parallel efficiency of `servoarm sweep` on this machine (issue 9).

    python bench/sweep_bench.py [--runs N] [--repeats R] [--workers W] [--output bench/RESULTS-sweep.md]

efficiency = serial time of N runs / (W * time of the same N runs on a W-worker local Dask
cluster), W = 2 by default (this machine's cores). The serial time runs servoarm.sweep.run_one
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
JOB = {"format": "servoarm-job/1", "name": "lin-test", "robot": "comau-nj130",
       "task": {"units": {"length": "mm", "angle": "deg"}, "angle_set": "paper",
                "start": {"pose": [1397.5, 0, 1346.9, 0, 90, 0], "config": [-1, -1, 1]},
                "limits": {"path_speed": 500},
                "moves": [{"type": "lin", "to": [1397.5, 300, 1346.9, 0, 90, 0]}]},
       "simulation": {"velocity_feedforward": 1, "torque_feedforward": 1, "fine_interpolation": True,
                      "settle_time": 0.3},
       "controller": {"preset": "consistent", "axes": [{"K_v": 30}, None, None, None, None, None]}}


def make_sweep(folder: Path, runs: int) -> Path:
    """A K_v x path speed grid of about `runs` runs of the issue's LIN job (0.3 m, 1.0-1.7 s simulated)."""
    speeds = [250, 400, 500, 650]
    gains = [10 + 70 * i / max(1, runs // len(speeds) - 1) for i in range(max(1, runs // len(speeds)))]
    path = folder / "bench-sweep.yaml"
    path.write_text(yaml.safe_dump({"format": "servoarm-sweep/1", "name": "bench", "job": JOB,
                                    "vary": [{"grid": {"controller.axes.0.K_v": gains,
                                                       "task.limits.path_speed": speeds}}]}))
    return path


def serial(sweep) -> float:
    from servoarm.sweep import run_one
    start = time.perf_counter()
    records = [run_one(run.job, str(sweep.folder), sweep.source) for run in sweep.runs]
    elapsed = time.perf_counter() - start
    failed = [r["error"] for r in records if r["status"] != "ok"]
    assert not failed, failed[0]
    return elapsed


def on_cluster(sweep, address: str, folder: Path) -> float:
    from servoarm.sweep import run_sweep
    start = time.perf_counter()
    outcome = run_sweep(sweep, folder, address, show_progress=False)
    elapsed = time.perf_counter() - start
    assert outcome.done == len(sweep.runs) and not outcome.lost and not outcome.failed, outcome
    return elapsed


def cold_start(sweep, workers: int, folder: Path) -> float:
    """The whole run_sweep with its own new local cluster, as `servoarm sweep` makes it."""
    from servoarm.sweep import run_sweep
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
    parser.add_argument("--output", type=Path, default=HERE / "RESULTS-sweep.md")
    parser.add_argument("--smoke", action="store_true", help="8 runs, 1 repeat (checks that it works)")
    args = parser.parse_args()
    if args.smoke:
        args.runs, args.repeats = 8, 1
    from servoarm.sweep import dask_client, read_sweep, run_one
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sweep = read_sweep(make_sweep(tmp, args.runs))
        run_one(sweep.runs[0].job, str(sweep.folder), sweep.source)  # imports and caches, as a worker's first run
        load_before = os.getloadavg()
        cold = cold_start(sweep, args.workers, tmp / "cold")
        serial_s, parallel_s = [], []
        with dask_client(workers=args.workers) as client:  # the command's own local cluster, kept up
            client.run(run_one, sweep.runs[0].job, str(sweep.folder), "warm")
            for i in range(args.repeats):
                serial_s.append(serial(sweep))
                parallel_s.append(on_cluster(sweep, client.scheduler.address, tmp / f"run{i}"))
                print(f"repeat {i + 1}: serial {serial_s[-1]:.2f} s, {args.workers} workers {parallel_s[-1]:.2f} s, "
                      f"efficiency {serial_s[-1] / (args.workers * parallel_s[-1]):.1%}", file=sys.stderr)
        load_after = os.getloadavg()
    efficiency = [s / (args.workers * p) for s, p in zip(serial_s, parallel_s)]
    per_run = [s / len(sweep.runs) * 1e3 for s in serial_s]
    text = f"""# servoarm sweep: parallel efficiency (issue 9)

- machine: {cpu_name()}, {os.cpu_count()} cores, Linux {platform.release()}, Python {platform.python_version()}
- date: {datetime.datetime.now():%Y-%m-%d %H:%M}
- command: `python bench/sweep_bench.py --runs {args.runs} --repeats {args.repeats} --workers {args.workers}`
- workload: {len(sweep.runs)} runs of the issue's LIN job (comau-nj130, 0.3 m at 250-650 mm/s, K_v of axis 1
  from 10 to 80 1/s, 1.0-1.7 s simulated at 125 us with fine interpolation), {args.repeats} repeats, serial and
  cluster alternating; median [min, max]
- load average before / after (1, 5, 15 min): {' '.join(f'{x:.2f}' for x in load_before)} / \
{' '.join(f'{x:.2f}' for x in load_after)} (the machine is shared: other work was running)

| measure | value |
|---|---|
| serial, one process [s] | {summary(serial_s)} |
| per run, serial [ms] | {summary(per_run, 1)} |
| on a {args.workers}-worker local cluster, up and warm [s] | {summary(parallel_s)} |
| parallel efficiency = serial / ({args.workers} x cluster) (aim: 85 % or better) | {summary([e * 100 for e in efficiency], 1)} % |
| the same runs with a new local cluster, as the command starts one (once) [s] | {cold:.3f} |

The cluster time includes the scheduler, the client and the writing of one Parquet file per run,
all of which share the two cores with the two workers.
"""
    args.output.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
