"""
A job, its report, and the comparison with a measurement
========================================================

A job file names the robot, the controller, the payload, the task (moves) and the simulation
options; ``servoarm run JOB.yaml --out DIR`` runs it through the whole chain and writes the time
series, ``summary.json``, figures and a self-contained ``report.html``. ``servoarm compare`` then
sets a run beside measurements from a real robot.
"""

# %%
# The example job: a LIN and a CIRC on the Comau NJ130 (``examples/jobs/lin-circ.yaml``).
import tempfile
from pathlib import Path

import numpy as np

from servoarm.cli.main import main

# The clone's examples/ (sphinx-gallery runs a tutorial in its own folder, without __file__).
here = Path(globals().get("__file__", Path.cwd() / "03_job_and_compare.py")).resolve().parent
examples = here.parents[1] / "examples"
print((examples / "jobs" / "lin-circ.yaml").read_text())

# %%
# Run it. The summary holds the TCP deviation at equal times per base axis, per-move transients,
# peaks and every limit reached.
out = Path(tempfile.mkdtemp())
main(["run", str(examples / "jobs" / "lin-circ.yaml"), "--out", str(out / "run"), "--quiet"])
from servoarm.twin.results import read_results

summary = read_results(out / "run").summary  # the result folder read back: a typed RunSummary
print("max deviation [mm]", summary.tcp.max_deviation_mm)
print("written:", sorted(p.name for p in (out / "run").iterdir()))

# %%
# A "measurement": the same path run 10 % faster in the middle (a re-timed robot), as a CSV with
# unit-suffixed columns. ``compare`` tells the two deviations apart: at equal times the timing
# shows; in space (distance to the simulated path) only the path error does.
from servoarm.twin.compare import read_result

sim = read_result(out / "run")
tau = np.arange(0.0, sim.t[-1], 0.01)
warped = tau + 0.1 * sim.t[-1] / np.pi * np.sin(np.pi * tau / sim.t[-1])
rows = np.column_stack([tau] + [np.interp(warped, sim.t, sim.position[:, i]) for i in range(3)])
np.savetxt(out / "measured.csv", rows, delimiter=",", header="t_s,x_m,y_m,z_m", comments="")
main(["compare", str(out / "run"), str(out / "measured.csv"), "--out", str(out / "compare")])

# %%
# What you should see: a deviation of tens of millimetres at equal times (the timing differs) and
# micrometres in space (the path is the same). Open ``report.html`` of the run in a browser for the
# plots and the 3D animation of the robot.
