# Comau NJ 130-2.0 ("NJ130 2.05"), the robot of the paper (Schleinitz et al.,
# "Modelling of a 6DoF Robot with Integration of a Controller Structure ...").
format: servoarm-robot/1
name: comau-nj130
description: Comau NJ 130-2.0 (NJ130 2.05), 130 kg payload, 2050 mm reach
units: {length: m, angle: deg}   # angles in degrees (joint speeds in deg/s, ...); the dynamics block is SI (rad/s)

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

# Dynamics: SI throughout. Nothing of this is published for the NJ 130-2.0: every value is an
# ESTIMATE, made as follows.
# - Masses: the Comau NJ60 CAD distribution (same 550/400/860/210 lower arm) scaled to the
#   1050 kg robot (comau-nj130-data.md 3.6, option A) for links 1-3 (link 1 reduced to 300 kg);
#   forearm and wrist heavier, after the NJ 130-2.6 (same payload, 3.3): 140, 40 and 8 kg.
#   Moving mass 827 kg; the base (about 220 kg) is fixed and not modelled.
# - Centres of mass and inertias: solids along the link geometry (carousel, upper-arm beam,
#   elbow housing on axis 4, forearm tube, wrist housing, flange with adapter).
# - Calibration to Table 4 (motor side holding torques at P0 = zero joints, simulation column
#   [0, -6, -5.741, 0, -1.572, 0] Nm): with the masses fixed, the gear ratios of axes 2, 3 and 5
#   are G_i = tau_joint_i(P0) / tau_motor_i(Table 4), with tau_joint = g(q) from the model:
#   -1097.50 / -6 = 182.916, -1030.79 / -5.741 = 179.549, -54.151 / -1.572 = 34.4473.
#   Axes 2 and 3 land inside the 150-270 of robots of this size; axis 5 is near the 37.152 of
#   Comau's Smart S2 wrist (comau-nj130-data.md 4), so axes 4 and 6 take that robot's 37.152, 80.
# - Axis 1: K_m = 1.23 Nm/A (Table 1) and the total motor-side inertia of Table 2,
#   J = 7.8e-3 kg m^2 (reference/cascade-tuning.md), at P0: J = J_rotor + M11(P0) / G1^2 with the rotor
#   estimate 2.0e-3 and M11(P0) = 288.418 kg m^2 gives G1 = sqrt(288.418 / 5.8e-3) = 222.9961.
# - Motor speed limits: the joint speed limits above times the gear ratio. Friction: small
#   estimates (the paper's model has none; its holding torques are frictionless, as these are
#   at rest). K_m, currents, rotor inertias and the motor circuits (for the explicit current
#   loop; back-EMF constant K_m / 1.5 as for a PMSM, 390 V = 680 V DC link / sqrt(3)): estimates.
dynamics:
  gravity: [0, 0, -9.81]
  # Link i in DH frame i (its origin and axes: servoarm show comau-nj130 / frames at q = 0).
  links:
    - {mass: 300, com: [-0.25, 0.15, 0],   inertia: {ixx: 18.3, iyy: 24.0, izz: 18.3}}   # carousel
    - {mass: 136, com: [-0.43, 0.05, 0],   inertia: {ixx: 1.73, iyy: 9.4, izz: 9.4}}     # upper arm
    - {mass: 203, com: [0, 0, 0],          inertia: {ixx: 8.5, iyy: 8.5, izz: 8.5}}      # elbow housing, J4-J6 motors
    - {mass: 140, com: [0, -0.31158, 0],   inertia: {ixx: 7.55, iyy: 1.6, izz: 7.55}}    # forearm tube
    - {mass: 40,  com: [0, 0, 0.1],        inertia: {ixx: 0.42, iyy: 0.42, izz: 0.42}}   # wrist housing
    - {mass: 8,   com: [0, 0, -0.02],      inertia: {ixx: 0.0217, iyy: 0.0217, izz: 0.04}}  # flange, adapter
  drives:
    - {gear_ratio: 222.9961, rotor_inertia: 2.0e-3, torque_constant: 1.23, max_current: 30, max_torque: 36.9, max_speed: 428.1, circuit: {resistance: 0.6, inductance: 6.0e-3, back_emf_constant: 0.82, voltage_limit: 390}, friction: {viscous: 1.0e-3, coulomb: 0.3}}
    - {gear_ratio: 182.916, rotor_inertia: 2.0e-3, torque_constant: 1.23, max_current: 30, max_torque: 36.9, max_speed: 351.2, circuit: {resistance: 0.6, inductance: 6.0e-3, back_emf_constant: 0.82, voltage_limit: 390}, friction: {viscous: 1.0e-3, coulomb: 0.3}}
    - {gear_ratio: 179.549, rotor_inertia: 2.0e-3, torque_constant: 1.23, max_current: 30, max_torque: 36.9, max_speed: 344.7, circuit: {resistance: 0.6, inductance: 6.0e-3, back_emf_constant: 0.82, voltage_limit: 390}, friction: {viscous: 1.0e-3, coulomb: 0.3}}
    - {gear_ratio: 37.152, rotor_inertia: 3.0e-4, torque_constant: 0.6, max_current: 20, max_torque: 12.0, max_speed: 123.2, circuit: {resistance: 2.0, inductance: 10.0e-3, back_emf_constant: 0.4, voltage_limit: 390}, friction: {viscous: 2.0e-4, coulomb: 0.1}}
    - {gear_ratio: 34.4473, rotor_inertia: 3.0e-4, torque_constant: 0.6, max_current: 20, max_torque: 12.0, max_speed: 114.2, circuit: {resistance: 2.0, inductance: 10.0e-3, back_emf_constant: 0.4, voltage_limit: 390}, friction: {viscous: 2.0e-4, coulomb: 0.1}}
    - {gear_ratio: 80, rotor_inertia: 3.0e-4, torque_constant: 0.6, max_current: 20, max_torque: 12.0, max_speed: 321.1, circuit: {resistance: 2.0, inductance: 10.0e-3, back_emf_constant: 0.4, voltage_limit: 390}, friction: {viscous: 2.0e-4, coulomb: 0.1}}

sources:
  kinematics: paper, Table 3; the same lengths as RoboDK's NJ 130-2.0 model (comau-nj130-data.md 2.1)
  joints.position: RoboDK robot library via SaltworkerMLU/robotkinematicscatalogue (comau-nj130-data.md 1.1)
  joints.velocity: ESTIMATE, not published for the NJ 130-2.0; the sister NJ 130-2.6's real limits (UKAEA CRCOpenROS2Driver)
  joints.acceleration: ESTIMATE, the NJ 130-2.6 driver's ruckig limits (UKAEA CRCOpenROS2Driver)
  joints.jerk: ESTIMATE, the NJ 130-2.6 driver's ruckig limits (UKAEA CRCOpenROS2Driver)
  controller_joints: J1 from the paper, J2 and J3 from the RoboDK geometry, J4-J6 from RoboDK's inv_joint (unverified)
  dynamics.links: ESTIMATE, sister robots' CAD masses scaled to 1050 kg, solids along the links (see the comment above)
  dynamics.drives.gear_ratio: ESTIMATE, axes 2, 3, 5 calibrated to the paper's Table 4, axis 1 to Table 2's J, axes 4 and 6 from the Comau Smart S2
  dynamics.drives.torque_constant: axis 1 the paper's Table 1 (1.23 Nm/A); axes 2-6 ESTIMATE
  dynamics.drives: rotor inertias, currents, torques, speeds, friction and motor circuits ESTIMATE
