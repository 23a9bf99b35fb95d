"""Tune the drive cascade of every axis (the paper's Table 2 and the rules as the theory states
them) and run the closed loop on a joint move. Run: python examples/03_cascade.py"""

import numpy as np

from servoarm.model.robot import Robot
from servoarm.drives.simulate import SimulationOptions, simulate
from servoarm.drives.tuning import tune_robot

robot = Robot.load("comau-nj130")
for preset in ("paper", "consistent"):
    axis1 = tune_robot(robot, preset)[0]
    print(f"{preset:10}  K_P = {axis1.K_P:.4f} Nm s/rad  T_n = {axis1.T_n * 1e3:.2f} ms  K_v = {axis1.K_v:.4f} 1/s")

# A rest-to-rest quintic move of 1 s on all axes, targets every T_Ax = 4 ms.
T = robot.dynamics.sample_times.position
t = np.arange(int(1.5 / T) + 1) * T
x = np.clip(t / 1.0, 0, 1)
s, ds = 10 * x**3 - 15 * x**4 + 6 * x**5, 30 * x**2 - 60 * x**3 + 30 * x**4
move = np.array([0.5, -0.3, 0.4, 0.8, 0.6, -1.0])
q, v = s[:, None] * move, ds[:, None] * move

for vff in (0.0, 1.0):
    result = simulate(robot, None, q, v_targets=v, options=SimulationOptions(velocity_feedforward=vff))
    print(
        f"velocity feedforward {vff:g}: largest following error per axis [mrad]",
        (np.abs(result.following_error).max(axis=0) * 1e3).round(4),
    )
