"""Compensate a job on the twin: iterative learning from the inverse of the cascade's lag, then
the corrected targets run as a job of their own. Run: python examples/09_compensation.py"""

import tempfile
from pathlib import Path

from servoarm.studies.compensation import compensate, write_compensation
from servoarm.twin.job import read_job, run_job

job = read_job(Path(__file__).parent / "jobs" / "circ-no-feedforward.yaml")
result = compensate(
    job,
    method="both",
    iterations=3,
    progress=lambda n, e: print(f"  iteration {n}: largest distance {e['max_distance_mm']:.5f} mm"),
)
s = result.summary()
print(
    f"{job.name}: {s['before']['max_distance_mm']:.4f} mm before, {s['after']['max_distance_mm']:.5f} mm after "
    f"({s['reduction']['max_distance']:.0f} times less); lead {s['learning_filter']['lead_samples'][0]} samples, "
    f"Q at {s['learning_filter']['cutoff_hz'][0]:g} Hz"
)

with tempfile.TemporaryDirectory() as folder:
    write_compensation(result, folder, with_robustness=False)
    again = run_job(read_job(Path(folder) / "compensated-job.yaml"))  # as `servoarm run` runs it
    print(f"compensated-job.yaml run again: {again.summary.tcp.max_distance_mm:.5f} mm from the planned path")
