"""
Identifying a robot from its measurements
=========================================

Manufacturers do not publish masses and inertias, so a twin predicts only what it was fitted to.
``servoarm identify`` fits the dynamic parameters (base parameters of the links and payload,
rotor inertias, friction, the balancer's scale) to measured joint angles and motor torques, read
through a column map, and validates the result on recordings it did not see. Here: the KUKA
KR300 R2500 ultra of ``data/kuka-kr300/``, fitted on trajectory A and checked on B.
"""

# %%
# The command line: the robot file is the prior and the structure, the column map says what each
# column of the recordings is (encoder side, torque side, units, the data's joint zero).
import json
import tempfile
from pathlib import Path

# The clone's folders (sphinx-gallery runs a tutorial in its own folder, without __file__).
here = Path(globals().get("__file__", Path.cwd() / "05_identify.py")).resolve().parent
root = here.parents[1]
data = root / "data" / "kuka-kr300"
columns = root / "examples" / "columns" / "kuka-kr300.yaml"
out = Path(tempfile.mkdtemp()) / "kr300-A"

from servoarm.cli.main import main

main(
    [
        "identify",
        "kuka-kr300-r2500-ultra",
        str(data / "trajectory-A.csv"),
        "--columns",
        str(columns),
        "--validate",
        str(data / "trajectory-B.csv"),
        "--out",
        str(out),
    ]
)

# %%
# The summary: per axis RMSE, NRMSE and R² of the motor torque on the fitted and on the held-out
# recording, every parameter with its standard deviation, the condition number.
summary = json.loads((out / "summary.json").read_text())
print(
    "method",
    summary["method"],
    "| condition number",
    f"{summary['condition_number']:.4g}",
    "|",
    len(summary["base_parameters"]),
    "base parameters, e.g.",
    summary["base_parameters"][0]["grouping"],
)
for group in ("fit", "validation"):
    for f in summary[group]:
        print(f"{group:10} {Path(f['file']).name}: RMSE [Nm]", [round(x, 3) for x in f["rmse_Nm"]])

# %%
# The held-out recording against the published model, axis by axis (motor torque RMSE while the
# robot moves, 1.8-8.2 s). The README of data/kuka-kr300 gives the published model's values.
import numpy as np

from servoarm.model.robot import Robot
from servoarm.studies.identification import identify, metrics

fit = identify(
    Robot.load("kuka-kr300-r2500-ultra"), [data / "trajectory-A.csv"], columns, validate=[data / "trajectory-B.csv"]
)
held_out = fit.validation[0]
ours = metrics(held_out.torque_raw, fit.predict(held_out), held_out.moving)["rmse_Nm"]
published = metrics(held_out.torque_raw, fit.predict(held_out, fit.model.prior), held_out.moving)["rmse_Nm"]
print("identified on A, RMSE on B [Nm]:", np.round(ours, 3))
print("published model, RMSE on B [Nm]:", np.round(published, 3))

import matplotlib.pyplot as plt

fig, ax = plt.subplots(figsize=(7, 3.5))
ax.bar(np.arange(1, 7) - 0.2, published, 0.4, label="published model")
ax.bar(np.arange(1, 7) + 0.2, ours, 0.4, label="identified on A")
ax.set_xlabel("axis")
ax.set_ylabel("RMSE of the motor torque on B [Nm]")
ax.legend(loc="upper right")

# %%
# What you should see: on every axis the model identified on A predicts B at least as well as the
# published model (about 10 % better on average), with 65 base parameters out of 91 and a
# physically consistent solution (positive masses, inertias a rigid body can have). The identified
# robot file is ``out/kuka-kr300-r2500-ultra-identified.yaml``; its ``sources`` say what it was
# fitted from. ``report.html`` shows measured against predicted torque per axis.
