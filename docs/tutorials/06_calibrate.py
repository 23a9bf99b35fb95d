"""
Calibrating a UR10 from laser-tracker data
==========================================

The UR10 of ``data/ur10-laser-tracker/`` was measured with a laser tracker following a probe on
its flange. Its data-sheet geometry leaves about 1 mm of error; a calibration fits the DH errors,
the tracker frame and the probe offset, and the calibrated robot file predicts the measured point
directly. See ``docs/calibration.md`` for the model and the command line.
"""

# %%
# The UR10 is not an OPW robot (its wrist is not spherical): it has a closed-form IK of its own
# class, with the same configuration flags. Here all 8 branches of one pose.
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from servoarm.io.columnmap import load_recording
from servoarm.model.robot import Robot
from servoarm.studies.calibration import calibrate, measured_poses, position_errors
from servoarm.studies.calibration_output import calibrated_robot

ur10 = Robot.load("ur10")
q = np.array([0.3, -1.2, 1.4, -0.8, 1.1, 0.4])
for s in ur10.ik(ur10.fk(q)).solutions:
    print(f"shoulder {s.arm:+d} elbow {s.elbow:+d} wrist {s.flip:+d}:", np.round(s.joints, 4))

# %%
# The measurements, read through the column map (joint columns, the measured probe position in
# the tracker frame). Half of the workspace of series B is fitted, the other half checked.
root = Path.cwd()
while not (root / "data" / "ur10-laser-tracker").is_dir():  # the tutorial runs from docs/ or the root
    root = root.parent
recording = load_recording(
    root / "data/ur10-laser-tracker/series_B_joint_configurations.csv",
    root / "examples/columns/ur10-laser-tracker.yaml",
)
poses = measured_poses(recording)
east = recording.poses["goal"].position[:, 0] >= 0
cal = calibrate(ur10, [poses.subset(east)])
v = cal.validate(poses.subset(~east))
print(f"poses not fitted: {v['before']['mean_mm']:.3f} mm nominal, {v['after']['mean_mm']:.3f} mm calibrated")

# %%
# What the data cannot show is found by the identification Jacobian and fixed, with the reason.
for name, why in cal.calibrated.fixed.items():
    print(f"{name:8s} {why}")

# %%
# The errors before and after on the fitted half.
before = position_errors(cal.model, cal.nominal.x, 0) * 1e3
after = position_errors(cal.model, cal.calibrated.x, 0) * 1e3
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.hist(before, bins=50, alpha=0.6, label="nominal DH, frames fitted")
ax.hist(after, bins=50, alpha=0.6, label="calibrated")
ax.set_xlabel("position error [mm]")
ax.set_ylabel("poses")
ax.legend()
plt.tight_layout()

# %%
# The calibrated robot file: its world frame is the tracker's, its tool the probe, its IK the UR
# closed form refined by Newton.
robot, text = calibrated_robot(cal, {"kinematics": "tutorial 06"}, "ur10-calibrated")
print(text[:600])
q = poses.q[1]
print("measured [m]", poses.position[1], " FK of the file [m]", np.round(robot.fk(q).position, 6))
print("IK:", robot.ik_method, "-", len(robot.ik(robot.fk(q), reference=q).solutions), "solutions")

# %%
# What you should see: eight IK solutions of the UR10, about 1.1 mm nominal and 0.4 mm
# calibrated error on the half of the workspace that was not fitted, d1, theta1, d3, d4, a6, d6
# and alpha6 fixed as not identifiable, the error histogram moved below 1 mm, and the calibrated
# file's FK within a few tenths of a millimetre of the measured probe position.
