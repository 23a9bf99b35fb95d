"""
A real robot's recording through the elastic twin
=================================================

The KUKA KR300 R2500 ultra of ``data/kuka-kr300/`` is bundled as ``kuka-kr300-r2500-ultra``:
its published model (DH, links, the identified 151 kg payload, gears, rotor inertias, the
identified friction law, the hydraulic counterbalance of axis 2 as a gas spring, the joint
stiffness and backlash) with link-side encoders closing the position loops of axes 1-3.
``servoarm replay`` runs the reference of a recording through the twin, with the robot's
published controller, and compares what the twin does with what the robot did: motor torques,
motor and link angles, and the link - motor angle difference that the elastic joints produce.
Here trajectory B, once with elastic and once with rigid joints.
"""

# %%
# The command line: the column map says what each column of the recording is; the controller
# file holds the published gains as servoarm's cascade represents them (P position loop, P speed
# loop, speed feedforward; the replay adds the model's full torque of the reference as feedforward).
import json
import tempfile
from pathlib import Path

# The clone's folders (sphinx-gallery runs a tutorial in its own folder, without __file__).
here = Path(globals().get("__file__", Path.cwd() / "04_kr300_twin.py")).resolve().parent
root = here.parents[1]
recording = root / "data" / "kuka-kr300" / "trajectory-B.csv"
columns = root / "examples" / "columns" / "kuka-kr300.yaml"
controller = root / "examples" / "controllers" / "kuka-kr300-published.yaml"
out = Path(tempfile.mkdtemp()) / "replay-B"

from servoarm.cli.main import main

main(
    [
        "replay",
        "kuka-kr300-r2500-ultra",
        str(recording),
        "--columns",
        str(columns),
        "--controller",
        str(controller),
        "--substeps",
        "3",
        "--rigid",
        "--out",
        str(out),
    ]
)

# %%
# The summary: per channel and axis the RMSE (in the channel's unit), the NRMSE (over the
# measured range) and R², for the elastic and the rigid twin.
summary = json.loads((out / "summary.json").read_text())
for twin in ("elastic", "rigid"):
    for name, channel in summary[twin]["channels"].items():
        print(f"{twin:8} {name:17} axes {channel['axes']}: RMSE", [f"{x:.3g}" for x in channel["rmse"]])

# %%
# The link - motor difference of axis 2, measured against both twins (each less its mean: the
# encoders' zero offsets are unknown). The rigid twin predicts none.
import matplotlib.pyplot as plt
import numpy as np
from servoarm.io.columnmap import load_recording
from servoarm.model.robot import Robot
from servoarm.twin.replay import read_controllers, replay

robot = Robot.load("kuka-kr300-r2500-ultra")
data = load_recording(recording, columns, robot.dynamics.drive.gear_ratio)
elastic = replay(robot, data, read_controllers(controller, robot), substeps=3)
difference = elastic.channels["link_minus_motor"]
fig, ax = plt.subplots(figsize=(8, 3.5))
ax.plot(elastic.t, np.degrees(difference.measured[:, 1]) * 3600, lw=0.8, label="measured")
ax.plot(elastic.t, np.degrees(difference.predicted[:, 1]) * 3600, lw=1.2, label="elastic twin")
ax.set_xlabel("t [s]")
ax.set_ylabel("axis 2: link - motor [arcsec]")
ax.legend(loc="upper right")

# %%
# What you should see: the twin follows the recording's angles to about 0.1-0.2 deg on axes
# 1-3, and its motor torques reach R² 0.82-0.87 there (inverse dynamics from the measured angles
# reach 0.95-0.97: the closed loop adds its own errors). The measured link - motor difference
# varies by about 110 arcsec (0.5 mrad) and follows the whole joint torque, friction included;
# the bundled file therefore puts the gear friction of axes 1-3 behind the spring
# (``friction_side: link``). The elastic twin then predicts that difference with R² of about 0.3-0.4
# and an RMSE of 0.40, 0.46 and 0.47 mrad on axes 1-3, against 0.52, 0.56 and 0.60 mrad for the
# rigid twin, which predicts none. The rest is hysteresis and encoder errors that the model does
# not have (data/kuka-kr300/README.md, "Elasticity"). ``report.html`` in the output folder shows
# every channel and axis.
