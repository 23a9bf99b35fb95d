"""
Compensation: corrected targets that make the twin follow the planned path
==========================================================================

Without feedforward, a P-PI cascade lags its target by v / K_v: at 0.5 m/s and K_v = 58.8 1/s
the NJ130's TCP runs 8.5 mm behind the planned path. ``servoarm compensate`` computes, on the
twin, the joint targets that make the actual path match the planned one, and writes them as a
job that ``servoarm run`` runs as it is (see the guide "Compensation on the twin").
"""

# %%
# The job: a LIN and a CIRC with 30 kg and no feedforward (``examples/jobs/circ-no-feedforward.yaml``).
import json
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from servoarm.cli.main import main
from servoarm.studies.compensation import compensate, convergence_figure, write_compensation
from servoarm.twin.job import read_job

here = Path(globals().get("__file__", Path.cwd() / "07_compensate.py")).resolve().parent
job_file = here.parents[1] / "examples" / "jobs" / "circ-no-feedforward.yaml"
job = read_job(job_file)

# %%
# ``both``: the inverse first (each joint target shifted ahead by its cascade's lag, 1 / K_v),
# then two iterations of learning (a lead-shifted, zero-phase Q-filtered update on the twin).
result = compensate(
    job,
    method="both",
    iterations=2,
    progress=lambda n, e: print(f"iteration {n}: largest distance {e['max_distance_mm']:.5f} mm"),
)
summary = result.summary()
print("learning filter:", summary["learning_filter"])
print("before [mm]:", summary["before"]["max_deviation_mm"])
print("after [mm]: ", summary["after"]["max_deviation_mm"])

# %%
# The files, and the compensated job run by ``servoarm run``: its deviation is measured against
# the original planned TCP (the reference columns of ``corrected-targets.csv``).
out = Path(tempfile.mkdtemp())
write_compensation(result, out, with_robustness=False)
print((out / "corrected-targets.csv").read_text().splitlines()[0])
main(["run", str(out / "compensated-job.yaml"), "--out", str(out / "run"), "--quiet"])
print("servoarm run [mm]:", json.loads((out / "run" / "summary.json").read_text())["tcp"]["max_deviation_mm"])

# %%
# The convergence.
fig = convergence_figure(summary)
plt.show()

# %%
# What you should see: 8.5 mm at most before (y, where the LIN runs), below 0.01 mm after two
# iterations of learning from the inverse, the same value from ``servoarm run``, and a lead of 4
# samples (16 ms: 1 / K_v = 17 ms in whole samples of 4 ms) with the Q filter at 30 Hz.
