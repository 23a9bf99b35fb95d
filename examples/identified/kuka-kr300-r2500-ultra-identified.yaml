# kuka-kr300-r2500-ultra-identified: dynamics identified by servoarm (links 1-5, payload, rotor inertias,
# friction, balancer); everything else as in the bundled robot kuka-kr300-r2500-ultra.
format: servoarm-robot/1
name: kuka-kr300-r2500-ultra-identified
description: KUKA KR 300 R2500 ultra (KR QUANTEC ultra), 300 kg rated payload, 2500 mm reach; the published model of Weigand
  et al. with its identified 151.2 kg payload
units: {length: m, angle: deg}
kinematics:
  dh:
  - {a: 0.35, d: -0.675, alpha: 90, theta_offset: 0}
  - {a: 1.15, d: -0.189, alpha: 0, theta_offset: 0}
  - {a: 0.041, d: 0.189, alpha: -90, theta_offset: 90}
  - {a: 0.0, d: -1.0, alpha: 90, theta_offset: 0}
  - {a: 0.0, d: 0.0, alpha: -90, theta_offset: 0}
  - {a: 0.0, d: -0.24, alpha: 180, theta_offset: 0}
base:
  rotation:
    angle_set: paper
    angles: [180, 0, 0]
tool:
  rotation:
    angle_set: paper
    angles: [0, -90, 0]
joints:
- name: A1
  position_dh: [-147, 147]
  velocity: 104.98
  acceleration: 180
- name: A2
  position_dh: [-140, -5]
  velocity: 100.98
  acceleration: 180
- name: A3
  position_dh: [-112, 153]
  velocity: 109.55
  acceleration: 180
- name: A4
  position_dh: [-350, 350]
  velocity: 162.35
  acceleration: 200
- name: A5
  position_dh: [-122.5, 122.5]
  velocity: 142.8
  acceleration: 200
- name: A6
  position_dh: [-350, 350]
  velocity: 221.15
  acceleration: 200
dynamics:
  gravity: [0, 0, -9.81]
  links:
  - mass: 419.3136772741513
    com: [-0.2922595626529519, 0.16407668943032871, -0.0037718779179385896]
    inertia: {ixx: 17.416845595754133, iyy: 51.06165423312136, izz: 46.95212127687412, ixy: 2.475253793301963, ixz: 4.307994924291908,
      iyz: 0.14507870799699235}
  - mass: 359.14533199532093
    com: [-0.6673296352134552, -0.0012441196067200604, 0.02115728692838673]
    inertia: {ixx: 7.595932905676365, iyy: 104.1034976682113, izz: 96.51875924063143, ixy: 0.4905045744921869, ixz: -3.9124453708030926,
      iyz: 0.17177124119737702}
  - mass: 105.79066441846768
    com: [-0.017734339505703762, -0.017801242009523544, -0.07582375726447034]
    inertia: {ixx: 10.88939923187564, iyy: 10.164857251800985, izz: 1.9465080795105987, ixy: 0.12042948492162425, ixz: -0.10031967407459139,
      iyz: -0.6043213660475206}
  - mass: 37.17866974782068
    com: [9.465454266081816e-05, 0.22408468335087223, -0.00029067273119078946]
    inertia: {ixx: 0.554749637271374, iyy: 0.21883676397228907, izz: 0.5564987680221469, ixy: 0.0007955105830414471, ixz: 0.00012457240488814185,
      iyz: -0.02201035831195583}
  - mass: 32.524661695469995
    com: [0.00022502687346204425, -0.07295490739351328, -0.008446315665518032]
    inertia: {ixx: 0.31251846209352285, iyy: 0.229680634987406, izz: 0.2870742182879412, ixy: -0.0005117529959729883, ixz: -0.0001878481900411053,
      iyz: -0.021971131145207854}
  - mass: 17.78
    com: [0, 0, -0.05]
  payload:
    mass: 147.00394744356245
    com: [0.0011468073930870108, -0.001606326281218199, 0.09481016523053862]
    inertia: {ixx: 1.8639504503461328, iyy: 1.839755967222636, izz: 2.338497925203537, ixy: -0.004126157048671159, ixz: 0.01502544329100582,
      iyz: -0.019007325585480957}
  drives:
  - gear_ratio: 256.85714285714283
    rotor_inertia: 0.010352906574955224
    torque_constant: 1.81
    max_current: 27.62
    max_torque: 50
    max_speed: 470.6
    friction: {viscous: 0.03090930693913284, coulomb: 0.12340503293616122, smoothing_speed: 256.8571429, offset: 0.03579062807601955,
      second_coulomb: 1.2880999416406707, second_smoothing_speed: 0.2241150622}
    elasticity: {stiffness: 4577800, damping: 3860, backlash: 3.0e-05}
    feedback: link
  - gear_ratio: 267.42857142857144
    rotor_inertia: 0.011654168379103822
    torque_constant: 1.89
    max_current: 26.46
    max_torque: 50
    max_speed: 471.3
    friction: {viscous: 0.027202363415801695, coulomb: 0.4429447420365334, smoothing_speed: 267.4285714, offset: -0.06062447893160106,
      second_coulomb: 1.6851289295482175, second_smoothing_speed: 0.005653960826}
    elasticity: {stiffness: 7518900, damping: 5780, backlash: 3.0e-05}
    feedback: link
  - gear_ratio: 252.33333333333334
    rotor_inertia: 0.011793930662992514
    torque_constant: 1.89
    max_current: 26.46
    max_torque: 50
    max_speed: 482.4
    friction: {viscous: 0.02555252379441785, coulomb: 0.3402254777960225, smoothing_speed: 252.3333333, offset: -0.0715045873149319,
      second_coulomb: 1.4772055167337645, second_smoothing_speed: 0.02501803212}
    elasticity: {stiffness: 4099900, damping: 3170, backlash: 3.0e-05}
    feedback: link
  - gear_ratio: 221.0
    rotor_inertia: 0.0017657623547181398
    torque_constant: 1.41
    max_current: 14.18
    max_torque: 20
    max_speed: 626.2
    friction: {viscous: 0.006717354126593691, coulomb: 0.2321088474378811, smoothing_speed: 221.0, offset: -0.02815142807191874,
      second_coulomb: 0.31893782628441725, second_smoothing_speed: 0.0584011031}
    elasticity: {stiffness: 10000, damping: 17, backlash: 3.0e-05}
    feedback: motor
  - gear_ratio: 239.61904761904762
    rotor_inertia: 0.0017361114094462016
    torque_constant: 1.41
    max_current: 14.18
    max_torque: 20
    max_speed: 597.2
    friction: {viscous: 0.013073706111567386, coulomb: 0.5308135297702932, smoothing_speed: 239.6190476, offset: 0.003699381953615386,
      second_coulomb: 0.10578376673320393, second_smoothing_speed: 0.05926108536}
    elasticity: {stiffness: 10000, damping: 41, backlash: 3.0e-05}
    feedback: motor
  - gear_ratio: 154.3231343283582
    rotor_inertia: 0.0017461924559183872
    torque_constant: 1.41
    max_current: 14.18
    max_torque: 20
    max_speed: 595.7
    friction: {viscous: 0.016400940707492807, coulomb: 0.0343314820173222, smoothing_speed: 154.3231343, offset: 0.05934348867208756,
      second_coulomb: 0.577924145935785, second_smoothing_speed: 0.03891397027}
    elasticity: {stiffness: 10000, damping: 15, backlash: 3.0e-05}
    feedback: motor
  balancer:
    kind: gas
    point_on_link1: [0.8, 0.0, 0.0]
    point_on_link2: [-1.1674311485495, 0.19923893961834913, 0.189]
    reference_length: 0.6
    piston_diameter: 0.055
    rod_diameter: 0.03
    gas_volume: 0.00096
    gas_mass: 0.16019157195101
    gas_constant: 296.8
    temperature: 328
    compressibility: 1.01
sources: {kinematics: 'Weigand et al., Robot_Identification 9e403c07, robot_model/model_KUKA_Quantec_Ultra_KR300.m (data/kuka-kr300/kr300-model.yaml
    dh)', base: 'the same file, trotx(180)', tool: 'the same file, troty(-90)', joints.position: the same file's qlim (kr300-model.yaml
    dh.qlim_deg), joints.velocity: 'ESTIMATE, the KR 120 R3900''s maximum motor speeds ($VEL_AXIS_MA, comau-nj130-data.md
    section 4, S10) over this robot''s gear ratios', joints.acceleration: 'ESTIMATE, not published; about three times the
    recordings'' largest', controller_joints: 'identity; the home pose A2 = -90, A3 = +90 deg is KUKA''s count (directions
    not independently confirmed, data/kuka-kr300/README.md)', dynamics.drives.gear_ratio: 'Weigand et al., model file G (kr300-model.yaml
    drives.gear_ratio.exact)', dynamics.drives.torque_constant: 'Weigand et al., para.k_T (kr300-model.yaml drives.torque_constant_k_T_Nm_per_A;
    unit inferred there)', dynamics.drives.max_speed: 'ESTIMATE, the KR 120 R3900''s $VEL_AXIS_MA (comau-nj130-data.md section
    4, S10)', dynamics.drives.max_torque: 'ESTIMATE; axes 1-3 the source''s para.torque_amp_limit = 50 (meaning undocumented),
    wrist 20 Nm', dynamics.drives.max_current: 'ESTIMATE, max_torque / torque_constant', dynamics.drives.elasticity: 'stiffness
    and backlash Weigand et al., para.c_rad / para.q_back of the recordings (kr300-model.yaml elasticity, units inferred);
    damping ESTIMATE (5 % of critical, see the comment)', dynamics.drives.feedback: 'link encoders on axes 1-3 (data/kuka-kr300/README.md,
    act_pos_se_deg and e_pos = q_ref - q_link)', dynamics.identified: 'servoarm identify --method physical (2026-12-15) from
    trajectory-A.csv, trajectory-B.csv through the column map kuka-kr300.yaml, prior the bundled robot kuka-kr300-r2500-ultra'}
