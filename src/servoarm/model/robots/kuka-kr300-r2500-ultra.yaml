# KUKA KR 300 R2500 ultra (KR QUANTEC ultra), as published with real measurements by
# J. Weigand, J. Ulmen, A. Janot, M. Ruskowski (TU Kaiserslautern / DFKI / ONERA), repository
# github.com/JonasWeigand/Robot_Identification, commit 9e403c07 (MIT licence, Copyright (c) 2021
# Jonas Weigand). The values are transcribed from data/kuka-kr300/kr300-model.yaml (a copy of
# that model as data, with the source file each value comes from); "[W: key]" below names the key
# of that file. The measurements themselves: data/kuka-kr300/trajectory-{A,B}.csv.
#
# Joint angles: servoarm's DH angle is the model coordinate of the source (the Robotics Toolbox
# joint variable, theta_offset applied inside the row), q = q_data + [0, -90, +90, 0, 0, 0] deg:
# zero of the recordings (the KUKA home pose) is q = [0, -90, 90, 0, 0, 0] deg. This is also
# KUKA's A1..A6 count (home A2 = -90, A3 = +90), so the controller map is the identity (the
# directions match KUKA's usual ones; not independently confirmed, data/kuka-kr300/README.md).
format: servoarm-robot/1
name: kuka-kr300-r2500-ultra
description: KUKA KR 300 R2500 ultra (KR QUANTEC ultra), 300 kg rated payload, 2500 mm reach; the published model of Weigand et al. with its identified 151.2 kg payload
units: {length: m, angle: deg}   # the dynamics block is SI (kg, m, s, rad, Nm)

kinematics:
  # [W: dh] standard DH rows (d, a, alpha, offset); A_i = Rz(q_i + theta_offset) Tz(d) Tx(a) Rx(alpha).
  dh:
    - {a: 0.350, d: -0.675, alpha: 90,  theta_offset: 0}
    - {a: 1.150, d: -0.189, alpha: 0,   theta_offset: 0}
    - {a: 0.041, d: 0.189,  alpha: -90, theta_offset: 90}
    - {a: 0.0,   d: -1.000, alpha: 90,  theta_offset: 0}
    - {a: 0.0,   d: 0.0,    alpha: -90, theta_offset: 0}
    - {a: 0.0,   d: -0.240, alpha: 180, theta_offset: 0}

# [W: base] world -> DH frame 0 is Rx(180 deg) (frame-0 z points down); [W: tool] flange -> tool
# is Ry(-90 deg), no translation. At the home pose the flange is at (1.59, 0, 1.784) m with the
# tool frame aligned with the world frame.
base: {rotation: {angle_set: paper, angles: [180, 0, 0]}}
tool: {rotation: {angle_set: paper, angles: [0, -90, 0]}}

# Ranges [W: dh.qlim_deg] (model coordinates = DH here). Speeds: ESTIMATE, the maximum motor
# speeds of the sister KR 120 R3900 ($VEL_AXIS_MA 4494, 4501, 4607, 5980, 5703, 5688 rpm, with
# the same motor family; reference/comau-nj130-data.md section 4, source S10) over this robot's
# gear ratios. Accelerations: ESTIMATE, not published; about three times what the recordings use
# (at most 57 deg/s^2 on axes 1-3 and 62 deg/s^2 on the wrist).
joints:
  - {name: A1, position_dh: [-147, 147],     velocity: 104.98, acceleration: 180}
  - {name: A2, position_dh: [-140, -5],      velocity: 100.98, acceleration: 180}
  - {name: A3, position_dh: [-112, 153],     velocity: 109.55, acceleration: 180}
  - {name: A4, position_dh: [-350, 350],     velocity: 162.35, acceleration: 200}
  - {name: A5, position_dh: [-122.5, 122.5], velocity: 142.80, acceleration: 200}
  - {name: A6, position_dh: [-350, 350],     velocity: 221.15, acceleration: 200}

dynamics:
  gravity: [0, 0, -9.81]            # [W: conventions.gravity_world_m_s2]
  # [W: links] mass, centre of mass and inertia about it in DH frame i. Link 6 is the axis-6
  # flange parts, a point mass of 17.78 kg at -0.05 m on z6 [W: links[5].m_axis6, r_axis6].
  links:
    - {mass: 395.40, com: [-0.353, 0.174, -0.004],  inertia: {ixx: 16.733765, iyy: 29.799119, izz: 32.814954, ixy: -1.703664, ixz: 4.404062, iyz: 0.129384}}
    - {mass: 339.12, com: [-0.709, -0.001, 0.023],  inertia: {ixx: 7.507819, iyy: 88.886691, izz: 88.673761, ixy: 0.430046, ixz: -4.396607, iyz: 0.173157}}
    - {mass: 105.21, com: [-0.018, -0.018, -0.076], inertia: {ixx: 10.783798, iyy: 10.186135, izz: 1.943179, ixy: 0.118474, ixz: -0.101950, iyz: -0.606384}}
    - {mass: 35.80,  com: [0.0, 0.236, 0.001],      inertia: {ixx: 0.425035, iyy: 0.217993, izz: 0.428465, ixy: -0.000004, ixz: -0.000027, iyz: -0.011353}}
    - {mass: 31.46,  com: [0.0, -0.080, -0.009],    inertia: {ixx: 0.283826, iyy: 0.229562, izz: 0.258266, ixy: -0.000004, ixz: -0.000120, iyz: -0.019521}}
    - {mass: 17.78,  com: [0, 0, -0.050]}
  # The identified payload [W: links[5].payload_variants.identified]: 151.2 kg at +0.1 m on z6.
  # The source gives it as a point mass, which leaves M(q) singular in axis 6 (nothing turns
  # with it but the rotor); its inertia here is an ESTIMATE: a solid steel cylinder of that mass
  # on the flange, 0.2 m long (centre 0.1 m out) with radius 0.175 m. Against the recordings it
  # changes the torque fit by at most 0.013 Nm RMSE (tests/test_kr300.py).
  payload: {mass: 151.19937682185594, com: [0, 0, 0.100], inertia: {ixx: 1.66, iyy: 1.66, izz: 2.32}}
  # Gear ratios [W: drives.gear_ratio.exact] 1798/7, 1872/7, 757/3, 221, 5032/21, 206793/1340;
  # rotor inertias [W: drives.rotor_inertia_motor_side_kg_m2]; torque constants
  # [W: drives.torque_constant_k_T_Nm_per_A]. Motor speed limits: ESTIMATE, the KR 120 R3900's
  # (see joints). Torque limits: ESTIMATE; 50 Nm on axes 1-3 is the source's para.torque_amp_limit
  # [W: controller.other_stored_values] (its meaning is not documented), 20 Nm on the wrist;
  # the recordings reach 19.5 and 5.1 Nm. Currents: the torque limit over k_T.
  #
  # Friction: the law the authors identified [W: friction.mat_law, set identified], joint side
  #   tau_f(qd) = f_asym + f_vis qd + f_coul tanh(s_f qd) + f_a tanh(f_b qd),
  # written on the motor side (w = G qd, tau_motor = tau_f / G):
  #   offset = f_asym / G, viscous = f_vis / G^2, coulomb = f_coul / G, smoothing_speed = G / s_f,
  #   second_coulomb = f_a / G, second_smoothing_speed = G / f_b.
  # f_asym = [4.2636, -16.6015, -17.6691, -11.5385, -0.3240, 10.5798] Nm,
  # f_vis = [1939.52, 1729.85, 1562.42, 280.490, 468.131, 384.412] Nm s/rad,
  # f_coul = [31.6487, 117.465, 85.6515, 49.7368, 111.061, 5.28567] Nm, s_f = 1 s/rad,
  # f_a = [318.644, 420.696, 291.520, 43.8752, 13.8313, 82.4303] Nm,
  # f_b = [1146.09, 47299.3, 10086.1, 3784.18, 4043.45, 3965.75] s/rad.
  # Axis 2's second step is so sharp (f_b = 47299 s/rad) that the simulator needs 3 substeps of
  # 125 us for it (it says so); inverse dynamics take the law as it is.
  #
  # Elasticity: joint stiffness [W: elasticity.stiffness_joint_side_Nm_per_rad c_rad] and total
  # backlash [W: elasticity.backlash_rad q_back] of the authors' earlier elastic-joint model (its
  # law is not published; units inferred there). The wrist's 1e4 Nm/rad is very soft (gravity
  # alone bends axis 5 by about 0.05 rad); the recordings' axes 1-3 suggest 1.5-5e6 Nm/rad
  # (data/kuka-kr300/README.md, "Elasticity"). Damping: ESTIMATE, not published: 5 % of critical
  # for each joint's own two-mass oscillation at the home pose, 2 * 0.05 * sqrt(c * m) with the
  # reduced inertia m = M_ii G^2 J_m / (M_ii + G^2 J_m). Link-side encoders on axes 1-3 close the
  # position loop there (the logged error is q_ref - q_link on axes 1-3, q_ref - q_motor on 4-6).
  # friction_side: link on axes 1-3: the identified law is a joint-side law in the link speed, and
  # the measured q_link - q_motor follows the whole joint torque, friction included (README,
  # "Elasticity": correlation -0.71 to -0.87 with G tau - G^2 J_m qdd), so the friction acts
  # behind the spring. Axes 4-6 have no link encoder to tell; their friction stays on the motor.
  drives:
    - {gear_ratio: 256.85714285714283, rotor_inertia: 0.00923, torque_constant: 1.81, max_current: 27.62, max_torque: 50, max_speed: 470.6,
       friction: {viscous: 0.02939753265, coulomb: 0.1232150737, smoothing_speed: 256.8571429, offset: 0.01659897505, second_coulomb: 1.240548999, second_smoothing_speed: 0.2241150622},
       elasticity: {stiffness: 4577800, damping: 3860, backlash: 3.0e-5}, feedback: link, friction_side: link}
    - {gear_ratio: 267.42857142857144, rotor_inertia: 0.0118, torque_constant: 1.89, max_current: 26.46, max_torque: 50, max_speed: 471.3,
       friction: {viscous: 0.0241876309, coulomb: 0.4392386216, smoothing_speed: 267.4285714, offset: -0.06207829311, second_coulomb: 1.573115567, second_smoothing_speed: 0.005653960826},
       elasticity: {stiffness: 7518900, damping: 5780, backlash: 3.0e-5}, feedback: link, friction_side: link}
    - {gear_ratio: 252.33333333333334, rotor_inertia: 0.0118, torque_constant: 1.89, max_current: 26.46, max_torque: 50, max_speed: 482.4,
       friction: {viscous: 0.02453857552, coulomb: 0.3394380345, smoothing_speed: 252.3333333, offset: -0.07002287624, second_coulomb: 1.155298725, second_smoothing_speed: 0.02501803212},
       elasticity: {stiffness: 4099900, damping: 3170, backlash: 3.0e-5}, feedback: link, friction_side: link}
    - {gear_ratio: 221.0, rotor_inertia: 0.00173, torque_constant: 1.41, max_current: 14.18, max_torque: 20, max_speed: 626.2,
       friction: {viscous: 0.005742923133, coulomb: 0.225053431, smoothing_speed: 221.0, offset: -0.05221060893, second_coulomb: 0.1985303762, second_smoothing_speed: 0.0584011031},
       elasticity: {stiffness: 10000, damping: 17, backlash: 3.0e-5}, feedback: motor}
    - {gear_ratio: 239.61904761904762, rotor_inertia: 0.00173, torque_constant: 1.41, max_current: 14.18, max_torque: 20, max_speed: 597.2,
       friction: {viscous: 0.00815313547, coulomb: 0.4634906234, smoothing_speed: 239.6190476, offset: -0.001352172054, second_coulomb: 0.05772195399, second_smoothing_speed: 0.05926108536},
       elasticity: {stiffness: 10000, damping: 41, backlash: 3.0e-5}, feedback: motor}
    - {gear_ratio: 154.3231343283582, rotor_inertia: 0.00173, torque_constant: 1.41, max_current: 14.18, max_torque: 20, max_speed: 595.7,
       friction: {viscous: 0.0161411769, coulomb: 0.03425066474, smoothing_speed: 154.3231343, offset: 0.06855592192, second_coulomb: 0.5341411653, second_smoothing_speed: 0.03891397027},
       elasticity: {stiffness: 10000, damping: 15, backlash: 3.0e-5}, feedback: motor}
  # The hydraulic counterbalance of axis 2 [W: counterbalance_axis2]: a nitrogen-loaded cylinder
  # anchored on link 1 at D = 0.8 m and on link 2 at k = 0.2 m from axis 2, the angle between
  # the anchors delta = q2 + 95 deg; its length sqrt(D^2 + k^2 - 2 D k cos(delta)) is D - k at
  # zero rod extension, where the gas (2 x 0.0795 kg nitrogen, Z = 1.01, R_s = 296.8 J/(kg K),
  # T = 328 K) fills 2 x 0.48 l. The source gives only D, k and delta; the anchor points here
  # put them in DH frames 1 and 2 with that geometry (point_on_link2 = (-a2 + k cos 95 deg,
  # k sin 95 deg, -d2)). It gives +631.7 Nm of load relief at the home pose (163.1 bar).
  balancer:
    kind: gas
    point_on_link1: [0.8, 0.0, 0.0]
    point_on_link2: [-1.1674311485495, 0.19923893961834912, 0.189]
    reference_length: 0.6
    piston_diameter: 0.055
    rod_diameter: 0.030
    gas_volume: 0.00096
    gas_mass: 0.159
    gas_constant: 296.8
    temperature: 328
    compressibility: 1.01

sources:
  kinematics: Weigand et al., Robot_Identification 9e403c07, robot_model/model_KUKA_Quantec_Ultra_KR300.m (data/kuka-kr300/kr300-model.yaml dh)
  base: the same file, trotx(180)
  tool: the same file, troty(-90)
  joints.position: the same file's qlim (kr300-model.yaml dh.qlim_deg)
  joints.velocity: ESTIMATE, the KR 120 R3900's maximum motor speeds ($VEL_AXIS_MA, comau-nj130-data.md section 4, S10) over this robot's gear ratios
  joints.acceleration: ESTIMATE, not published; about three times the recordings' largest
  controller_joints: identity; the home pose A2 = -90, A3 = +90 deg is KUKA's count (directions not independently confirmed, data/kuka-kr300/README.md)
  dynamics.links: Weigand et al., model_KUKA_Quantec_Ultra_KR300.m (kr300-model.yaml links), inertia order [Ixx Iyy Izz Ixy Iyz Ixz] confirmed there
  dynamics.payload: mass and centre Weigand et al., data/data_ref.mat m_payload index 3.048 = 151.2 kg (kr300-model.yaml payload_variants.identified); inertia ESTIMATE (a steel cylinder of that mass)
  dynamics.drives.gear_ratio: Weigand et al., model file G (kr300-model.yaml drives.gear_ratio.exact)
  dynamics.drives.rotor_inertia: Weigand et al., model file Jm (kr300-model.yaml drives.rotor_inertia_motor_side_kg_m2)
  dynamics.drives.torque_constant: Weigand et al., para.k_T (kr300-model.yaml drives.torque_constant_k_T_Nm_per_A; unit inferred there)
  dynamics.drives.max_speed: ESTIMATE, the KR 120 R3900's $VEL_AXIS_MA (comau-nj130-data.md section 4, S10)
  dynamics.drives.max_torque: ESTIMATE; axes 1-3 the source's para.torque_amp_limit = 50 (meaning undocumented), wrist 20 Nm
  dynamics.drives.max_current: ESTIMATE, max_torque / torque_constant
  dynamics.drives.friction: Weigand et al., data/data_ref.mat identified friction law (kr300-model.yaml friction.mat_law.sets.identified), converted to the motor side
  dynamics.drives.elasticity: stiffness and backlash Weigand et al., para.c_rad / para.q_back of the recordings (kr300-model.yaml elasticity, units inferred); damping ESTIMATE (5 % of critical, see the comment)
  dynamics.drives.friction_side: link on axes 1-3 from the recordings (data/kuka-kr300/README.md "Elasticity", the link-motor difference follows the joint torque with friction); motor on 4-6 (no evidence)
  dynamics.drives.feedback: link encoders on axes 1-3 (data/kuka-kr300/README.md, act_pos_se_deg and e_pos = q_ref - q_link)
  dynamics.balancer: Weigand et al., ident_functions/hydraulic_weight_counterbalance.m (kr300-model.yaml counterbalance_axis2); anchor directions chosen to give its angle delta = q2 + 95 deg
