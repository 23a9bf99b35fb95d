"""The KUKA KR300 with elastic joints: its published model against its real torques, its natural
frequencies, and how far it bends under a process force. Run: python examples/08_elastic_kr300.py"""

from pathlib import Path

import numpy as np

from servoarm.io.columnmap import load_recording
from servoarm.model.elasticity import deflection, modes
from servoarm.model.robot import Robot
from servoarm.io.signals import savgol_derivatives
from servoarm.twin.replay import fit_errors, motor_torque_along

ROOT = Path(__file__).resolve().parents[1]
robot = Robot.load("kuka-kr300-r2500-ultra")
G = robot.dynamics.drive.gear_ratio

# 1. Inverse dynamics along recording B (link encoders on axes 1-3) against the measured torque.
rec = load_recording(ROOT / "data/kuka-kr300/trajectory-B.csv", ROOT / "examples/columns/kuka-kr300.yaml", G)
q = rec.joint_angles("link")
qd, qdd = savgol_derivatives(np.arange(rec.n) * 0.004, q, [41, 41, 41, 11, 11, 11])
moving = (rec.time >= 1.8) & (rec.time <= 8.2)
fit = fit_errors(motor_torque_along(robot, q, qd, qdd)[moving], rec.motor_torques(G)[moving])
print("motor torque, trajectory B, 1.8-8.2 s: RMSE [Nm]", np.round(fit["rmse"], 3), " R^2", np.round(fit["r2"], 3))

# 2. Natural frequencies at a working pose, motors held and free.
pose = np.radians([20, -80, 100, 30, 40, -10])
for motors in ("locked", "free"):
    print(f"natural frequencies, motors {motors} [Hz]", np.round(modes(robot, pose, motors).frequencies_hz, 2))

# 3. A 1 kN process force pushing the tool back along its axis, and the robot's own weight.
d = deflection(robot, pose, [0, 0, -1000, 0, 0, 0], frame="tool")
print(
    "TCP deflection under 1 kN [mm]",
    np.round(d.tcp_deflection[:3] * 1e3, 3),
    " under gravity [mm]",
    np.round(d.gravity_tcp_deflection[:3] * 1e3, 3),
)
print("Cartesian stiffness along world z [N/mm]", round(d.cartesian_stiffness[2, 2] / 1e3, 1))
