"""Run a job through the whole chain from Python, then compare the run with a "measurement":
the same path with another velocity profile. Run: python examples/05_job.py"""

import tempfile
from pathlib import Path

import numpy as np

from servoarm.twin.compare import Measurement, compare, read_result
from servoarm.twin.job import read_job, run_job
from servoarm.twin.results import write_results

job = read_job(Path(__file__).parent / "jobs" / "lin-circ.yaml")
result = run_job(job)
s = result.summary  # a servoarm.twin.results.RunSummary; s.to_dict() is summary.json
print(
    f"{job.name}: {s.duration_s:.2f} s; largest TCP deviation at equal times "
    f"{s.tcp.max_distance_mm:.4f} mm, orientation {s.tcp.max_orientation_deviation_deg:.5f} deg"
)
for move in s.moves:
    print(
        f"  move {move.move}: start delay {move.start.delay_s}, end overshoot "
        f"{move.end.overshoot_mm:.4f} mm, settled after {move.end.settling_time_s} s"
    )
print("limits reached:", s.warnings or "none")

with tempfile.TemporaryDirectory() as folder:
    write_results(result, folder)
    sim = read_result(folder)
    # The robot of this "measurement" runs the same path, but 10 % faster in the middle.
    tau = np.arange(0.0, sim.t[-1], 0.01)
    warped = tau + 0.1 * sim.t[-1] / np.pi * np.sin(np.pi * tau / sim.t[-1])
    path = np.stack([np.interp(warped, sim.t, sim.position[:, i]) for i in range(3)], axis=1)
    summary, _ = compare(sim, Measurement(tau, position=path))
    print(
        f"against the re-timed path: {summary['equal_times']['tcp_position_mm']['max_distance']:.1f} mm at "
        f"equal times, {summary['spatial']['tcp_position_mm']['max_distance']:.5f} mm in space"
    )
