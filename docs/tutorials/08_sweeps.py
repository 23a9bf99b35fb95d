"""
Sweeps on a local Dask cluster and on a scheduler
=================================================

A sweep file names one base job and the fields to vary (grids, zipped lists, seeded random
samples). ``servoarm sweep SWEEP.yaml --out DIR`` runs every variation on Dask, stores each
finished run at once, resumes where it stopped, and ends with a summary table and plots.
"""

# %%
# A small sweep: the position gain K_v of axis 1 against the path speed of a 0.3 m LIN.
import logging
import tempfile
from pathlib import Path

logging.getLogger("distributed").setLevel(logging.WARNING)  # Dask's start-up lines are not the point here
folder = Path(tempfile.mkdtemp())
(folder / "kv.yaml").write_text("""\
format: servoarm-sweep/1
name: kv-speed
job:
  format: servoarm-job/1
  name: lin
  robot: comau-nj130
  task:
    units: {length: mm, angle: deg}
    angle_set: paper
    start: {pose: [1397.5, 0, 1346.9, 0, 90, 0], config: [-1, -1, 1]}
    limits: {path_speed: 500}
    moves:
      - {type: lin, to: [1397.5, 300, 1346.9, 0, 90, 0]}
  simulation: {velocity_feedforward: 0, torque_feedforward: 0, settle_time: 0.2}
  controller: {preset: consistent}
vary:
  - grid:
      controller.axes.0.K_v: [10, 20, 40]     # 1/s
      task.limits.path_speed: [250, 500]      # mm/s
plot_values: [max_distance_mm]
""")

# %%
# On a local cluster: servoarm starts one with a process per core (``--workers N`` to choose).
from servoarm.cli.main import main

main(["sweep", str(folder / "kv.yaml"), "--out", str(folder / "local"), "--workers", "2", "--quiet"])
print((folder / "local" / "summary.csv").read_text()[:600])

# %%
# On a scheduler: any Dask cluster reachable by address; here one started in this process. The
# runs are the same, so a second sweep into the same folder would only resume.
from dask.distributed import LocalCluster

with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
    main(
        [
            "sweep",
            str(folder / "kv.yaml"),
            "--out",
            str(folder / "cluster"),
            "--scheduler",
            cluster.scheduler_address,
            "--quiet",
        ]
    )

import csv  # noqa: E402


def deviations(name):
    with open(folder / name / "summary.csv") as f:
        return [float(row["max_distance_mm"]) for row in csv.DictReader(f)]


print("local  ", deviations("local"))
print("cluster", deviations("cluster"))
print("same results on both:", deviations("local") == deviations("cluster"))

# %%
# What you should see: six runs each time, a deviation that grows with the path speed and falls
# with K_v (without feedforward the lag is v/K_v), and the same numbers from both clusters.
