"""Speed of identification (issue 16): the KR300's two 10 s recordings at 4 ms (data/kuka-kr300),
read through the column map, filtered and differentiated, the regressor built and solved, per
method. The aim: at most 5 s for the physically consistent estimate from both recordings.

    python bench/identify_bench.py [--repeats N] [--output bench/RESULTS-identify.md]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
from run import machine  # noqa: E402  (the same machine line as bench/RESULTS.md)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--output", type=Path, help="write the results as Markdown")
    args = parser.parse_args(argv)
    from servoarm.model.robot import Robot
    from servoarm.studies.identification import identify

    data = [ROOT / "data" / "kuka-kr300" / f"trajectory-{n}.csv" for n in "AB"]
    columns = ROOT / "examples" / "columns" / "kuka-kr300.yaml"
    robot = Robot.load("kuka-kr300-r2500-ultra")
    identify(robot, data[:1], columns, method="ols")  # imports and caches warm
    rows = []
    for method in ("ols", "wls", "physical"):
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            identify(robot, data, columns, method=method)
            times.append(time.perf_counter() - t0)
        rows.append((method, statistics.median(times), min(times), max(times)))
    lines = [
        "# Identification speed (issue 16)",
        "",
        f"Machine: {machine()}.",
        "",
        "The KR300's recordings A and B together (2 x 2501 samples at 4 ms, 91 parameters, 65 base "
        "parameters): column map, filtering, differentiation, regressor, base parameters, estimate. "
        f"Median of {args.repeats} runs [min, max].",
        "",
        "| method | time [s] (aim: at most 5) |",
        "|---|---|",
    ]
    lines += [f"| {m} | {med:.2f} [{lo:.2f}, {hi:.2f}] |" for m, med, lo, hi in rows]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.output:
        args.output.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
