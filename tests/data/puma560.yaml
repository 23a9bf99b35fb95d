# Puma 560 in standard DH with the dynamic parameters of robotics-toolbox-python
# (petercorke/robotics-toolbox-python roboticstoolbox/models/DH/Puma560.py), for the
# independent check of the dynamics against that toolbox's published rne values.
# RTB gives the motor inertia Jm, gear ratio G, viscous friction B and Coulomb friction
# Tc = [Tc+, Tc-] at the motor side, as the dynamics block here does; only Tc+ is used (the
# tests run with positive joint speeds).
format: servoarm-robot/1
name: puma560
units: {length: m, angle: rad}
kinematics:
  dh:
    - {a: 0,      d: 0.67183, alpha: 1.5707963267948966}
    - {a: 0.4318, d: 0,       alpha: 0}
    - {a: 0.0203, d: 0.15005, alpha: -1.5707963267948966}
    - {a: 0,      d: 0.4318,  alpha: 1.5707963267948966}
    - {a: 0,      d: 0,       alpha: -1.5707963267948966}
    - {a: 0,      d: 0,       alpha: 0}
joints:
  - {name: J1, position_dh: [-2.7925, 2.7925], velocity: 1, acceleration: 1}
  - {name: J2, position_dh: [-1.9199, 1.9199], velocity: 1, acceleration: 1}
  - {name: J3, position_dh: [-2.3562, 2.3562], velocity: 1, acceleration: 1}
  - {name: J4, position_dh: [-4.6426, 4.6426], velocity: 1, acceleration: 1}
  - {name: J5, position_dh: [-1.7453, 1.7453], velocity: 1, acceleration: 1}
  - {name: J6, position_dh: [-4.6426, 4.6426], velocity: 1, acceleration: 1}
dynamics:
  gravity: [0, 0, -9.81]
  links:
    - {mass: 0,    com: [0, 0, 0],                 inertia: {ixx: 0,      iyy: 0.35,   izz: 0}}
    - {mass: 17.4, com: [-0.3638, 0.006, 0.2275],  inertia: {ixx: 0.13,   iyy: 0.524,  izz: 0.539}}
    - {mass: 4.8,  com: [-0.0203, -0.0141, 0.070], inertia: {ixx: 0.066,  iyy: 0.086,  izz: 0.0125}}
    - {mass: 0.82, com: [0, 0.019, 0],             inertia: {ixx: 1.8e-3, iyy: 1.3e-3, izz: 1.8e-3}}
    - {mass: 0.34, com: [0, 0, 0],                 inertia: {ixx: 0.3e-3, iyy: 0.4e-3, izz: 0.3e-3}}
    - {mass: 0.09, com: [0, 0, 0.032],             inertia: {ixx: 0.15e-3, iyy: 0.15e-3, izz: 0.04e-3}}
  drives:
    - {gear_ratio: -62.6111, rotor_inertia: 200e-6, torque_constant: 1, max_current: 1, max_torque: 1, max_speed: 1, friction: {viscous: 1.48e-3, coulomb: 0.395, smoothing_speed: 1e-6}}
    - {gear_ratio: 107.815,  rotor_inertia: 200e-6, torque_constant: 1, max_current: 1, max_torque: 1, max_speed: 1, friction: {viscous: 0.817e-3, coulomb: 0.126, smoothing_speed: 1e-6}}
    - {gear_ratio: -53.7063, rotor_inertia: 200e-6, torque_constant: 1, max_current: 1, max_torque: 1, max_speed: 1, friction: {viscous: 1.38e-3, coulomb: 0.132, smoothing_speed: 1e-6}}
    - {gear_ratio: 76.0364,  rotor_inertia: 33e-6,  torque_constant: 1, max_current: 1, max_torque: 1, max_speed: 1, friction: {viscous: 71.2e-6, coulomb: 11.2e-3, smoothing_speed: 1e-6}}
    - {gear_ratio: 71.923,   rotor_inertia: 33e-6,  torque_constant: 1, max_current: 1, max_torque: 1, max_speed: 1, friction: {viscous: 82.6e-6, coulomb: 9.26e-3, smoothing_speed: 1e-6}}
    - {gear_ratio: 76.686,   rotor_inertia: 33e-6,  torque_constant: 1, max_current: 1, max_torque: 1, max_speed: 1, friction: {viscous: 36.7e-6, coulomb: 3.96e-3, smoothing_speed: 1e-6}}
