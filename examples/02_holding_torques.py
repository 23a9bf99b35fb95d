"""Holding torques of the paper's robot at P0 against the paper's Table 4, and what a payload
changes. Run: python examples/02_holding_torques.py"""

import numpy as np

from servoarm.model.dynamics import BodyInertia
from servoarm.twin.paper import TABLE4_ROBOT, TABLE4_SIMULATION
from servoarm.model.robot import Robot

robot = Robot.load("comau-nj130")
dyn = robot.dynamics
q = np.zeros(6)  # P0

print("axis  joint torque [Nm]  motor torque [Nm]  paper simulation  real robot  current [A]")
joint = dyn.holding_torque(q)
motor = dyn.motor_holding_torque(q)
for i in range(6):
    print(
        f"  {i + 1}  {joint[i]:15.2f}  {motor[i]:15.3f}  {TABLE4_SIMULATION[i]:14.3f}  {TABLE4_ROBOT[i]:10.2f}"
        f"  {dyn.motor_current(motor)[i]:10.3f}"
    )

loaded = dyn.with_payload(BodyInertia.point_mass(130.0, robot.tool[:3, 3]))  # the rated 130 kg at the TCP
print("\nwith 130 kg at the TCP, motor torques [Nm]:", loaded.motor_holding_torque(q).round(3))
