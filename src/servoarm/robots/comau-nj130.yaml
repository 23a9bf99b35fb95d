# Comau NJ 130-2.0 ("NJ130 2.05"), the robot of the paper (Schleinitz et al.,
# "Modelling of a 6DoF Robot with Integration of a Controller Structure ...").
format: servoarm-robot/1
name: comau-nj130
description: Comau NJ 130-2.0 (NJ130 2.05), 130 kg payload, 2050 mm reach
units: {length: m, angle: deg}   # every angle in this file is in degrees (speeds in deg/s, ...)

kinematics:
  # Table 3 of the paper, with the theta_2 offset of -90 deg that puts the zero pose of
  # Figure 3 at P0 = [1.37158, 0, 1.62, 0, 1.5708, 0] (paper angle set). The paper prints alpha
  # in radians under a [deg] heading; here it is in degrees. d4 = sqrt(0.58) = sqrt(0.79^2 - 0.21^2).
  dh:
    - {a: 0.40, d: 0.55,      alpha: -90, theta_offset: 0}
    - {a: 0.86, d: 0.0,       alpha: 0,   theta_offset: -90}
    - {a: 0.21, d: 0.0,       alpha: -90, theta_offset: 0}
    - {a: 0.0,  d: 0.7615773, alpha: 90,  theta_offset: 0}
    - {a: 0.0,  d: 0.0,       alpha: -90, theta_offset: 0}
    - {a: 0.0,  d: 0.21,      alpha: 0,   theta_offset: 0}

# The paper's TCP frame is DH frame 6 turned by 180 deg about its z axis (then FK(0) = P0, and
# this frame equals the flange frame of the OPW model of the NJ 130-2.0 for the controller
# angles below). No tool is mounted.
tool: {position: [0, 0, 0], rotation: {angle_set: paper, angles: [0, 0, 180]}}

# Controller joint angles J = sign * theta_DH + offset:
#   J1 = -theta1          the paper: theta1 turns by -90 deg in the controller's count from P1
#                         to P2 while the DH theta1 goes from 0 to +90 deg.
#   J2 = theta2           +J2 tilts the arm forward; J2 = 0 is the upper arm vertical.
#   J3 = -theta3 - 90     J3 = -90 deg is the forearm horizontal (DH zero), J3 = 0 vertical.
#   J4 = -theta4, J5 = theta5, J6 = -theta6
# J4..J6 follow RoboDK's inv_joint [-1, 1, -1, -1, 1, -1] through the OPW model of
# reference/comau-nj130-data.md (2.2); tests/test_robots.py checks that this map makes the
# DH model and that OPW model agree in full pose. Not checked against a real controller.
controller_joints:
  sign:   [-1, 1, -1, -1, 1, -1]
  offset: [0, 0, -90, 0, 0, 0]

# Ranges: RoboDK library (controller degrees) J1 [-180, 180], J2 [-60, 125],
# J3 [-165, -15.42], J4 [-200, 200], J5 [-120, 120], J6 [-720, 720], mapped to DH angles with
# the map above (theta = sign * (J - offset); a sign of -1 swaps the ends). The upper controller
# J3 limit, the lower DH theta3 limit, is just short of the stretched elbow (DH theta3 = -74.584 deg).
joints:
  - {name: J1, position_dh: [-180, 180],    velocity: 110, acceleration: 600,  jerk: 10000}
  - {name: J2, position_dh: [-60, 125],     velocity: 110, acceleration: 500,  jerk: 10000}
  - {name: J3, position_dh: [-74.58, 75],   velocity: 110, acceleration: 850,  jerk: 15000}
  - {name: J4, position_dh: [-200, 200],    velocity: 190, acceleration: 3400, jerk: 90000}
  - {name: J5, position_dh: [-120, 120],    velocity: 190, acceleration: 3300, jerk: 90000}
  - {name: J6, position_dh: [-720, 720],    velocity: 230, acceleration: 4200, jerk: 115000}

sources:
  kinematics: paper, Table 3; the same lengths as RoboDK's NJ 130-2.0 model (comau-nj130-data.md 2.1)
  joints.position: RoboDK robot library via SaltworkerMLU/robotkinematicscatalogue (comau-nj130-data.md 1.1)
  joints.velocity: ESTIMATE, not published for the NJ 130-2.0; the sister NJ 130-2.6's real limits (UKAEA CRCOpenROS2Driver)
  joints.acceleration: ESTIMATE, the NJ 130-2.6 driver's ruckig limits (UKAEA CRCOpenROS2Driver)
  joints.jerk: ESTIMATE, the NJ 130-2.6 driver's ruckig limits (UKAEA CRCOpenROS2Driver)
  controller_joints: J1 from the paper, J2 and J3 from the RoboDK geometry, J4-J6 from RoboDK's inv_joint (unverified)
