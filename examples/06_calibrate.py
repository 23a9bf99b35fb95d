"""Calibrate the UR10 from laser-tracker measurements and check it on poses it has not seen.

Fits the DH errors, the tracker frame, the probe offset and the joint compliance on the poses of
series B with x >= 0 (base_link) and validates on the other half of the workspace; then writes
the calibrated robot file and solves its IK. Run from the repository root:
``python examples/06_calibrate.py`` (about 15 s).
"""

import tempfile
from pathlib import Path

import numpy as np

from servoarm.io.columnmap import load_recording
from servoarm.model.robot import Robot
from servoarm.studies.calibration import CalibrationOptions, calibrate, deflected_joints, measured_poses
from servoarm.studies.calibration_output import calibrated_robot

ROOT = Path(__file__).resolve().parent.parent
recording = load_recording(
    ROOT / "data/ur10-laser-tracker/series_B_joint_configurations.csv",
    ROOT / "examples/columns/ur10-laser-tracker.yaml",
)
poses = measured_poses(recording)
east = recording.poses["goal"].position[:, 0] >= 0  # commanded x in base_link

# The gravity torques of the links (the probe's mass is not known: payload_mass=... would add it).
cal = calibrate(Robot.load("ur10"), [poses.subset(east)], CalibrationOptions(compliance=True))
v = cal.validate(poses.subset(~east))
print(
    f"validation on {v['after']['rows']} poses not fitted: mean {v['before']['mean_mm']:.3f} mm nominal, "
    f"{v['after']['mean_mm']:.3f} mm calibrated (max {v['after']['max_mm']:.3f} mm)"
)
print("fixed:", ", ".join(f"{name} ({why.split(':')[0]})" for name, why in cal.calibrated.fixed.items()))
for name in ("a2", "a3", "theta2", "compliance2", "compliance3"):
    i = cal.model.index(name)
    print(f"  {name:12s} {cal.calibrated.x[i] - cal.model.x0[i]:+.3e} +- {cal.calibrated.sigma[i]:.1e}")

robot, text = calibrated_robot(cal, {"kinematics": "examples/06_calibrate.py"}, "ur10-calibrated")
out = Path(tempfile.mkdtemp()) / "ur10-calibrated.yaml"
out.write_text(text)
q = deflected_joints(robot, poses.q[1:2])[0]  # link-side joints of the second pose (the first is singular)
solutions = robot.ik(robot.fk(q), reference=q)
print(
    f"wrote {out}; its IK ({robot.ik_method}) finds {len(solutions.solutions)} solutions, the nearest "
    f"{np.abs(solutions.nearest().joints - q).max():.1e} rad from the measured joints"
)
