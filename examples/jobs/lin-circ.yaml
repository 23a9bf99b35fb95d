# A job: the NJ130 runs a LIN, a CIRC and back through the closed loop, carrying 30 kg.
# Run: servoarm run examples/jobs/lin-circ.yaml --out out/lin-circ
format: servoarm-job/1
name: NJ130 LIN and CIRC with 30 kg
robot: comau-nj130
payload: {mass: 30, com: [0, 0, 0.15], inertia: {ixx: 0.3, iyy: 0.3, izz: 0.15}}
task:
  units: {length: mm, angle: deg}
  angle_set: paper
  start: {pose: [1397.5, 0, 1346.9, 0, 90, 0], config: [-1, -1, 1]}
  limits: {path_speed: 800, path_acceleration: 3000}
  moves:
    - {type: lin, to: [1397.5, 600, 1346.9, 0, 90, 0], dwell: 0.2}
    - {type: circ, via: [1200, 800, 1200], to: [1000, 600, 1346.9, 0, 90, 0]}
    - {type: lin, to: [1397.5, 0, 1346.9, 0, 90, 0]}
controller: {preset: consistent}
simulation: {velocity_feedforward: 1, torque_feedforward: 1, fine_interpolation: true, settle_time: 0.5}
