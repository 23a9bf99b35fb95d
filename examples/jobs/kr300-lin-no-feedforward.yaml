# A job for `servoarm compensate`: the KUKA KR300 R2500 ultra with its identified 151.2 kg payload
# (from its robot file) on a 300 mm LIN at 0.3 m/s, with a plain P-PI cascade (no feedforward).
# Run: servoarm compensate examples/jobs/kr300-lin-no-feedforward.yaml --out out/kr300-compensated
# With the robot file's elastic joints (link encoders on A1-A3, 5 %-damped springs) the consistent
# tuning rings on the wrist, and compensation only brings 12.25 mm to about 6.5-8 mm: the known hard
# case of docs/compensation.md ("Not yet"); tests/test_compensation.py uses motor encoders instead.
format: servoarm-job/1
name: KR300 LIN without feedforward, 151.2 kg
robot: kuka-kr300-r2500-ultra
task:
  units: {length: mm, angle: deg}
  angle_set: kuka
  start: {joints: [0, -90, 90, 0, 45, 0]}
  limits: {path_speed: 300, path_acceleration: 1500}
  moves:
    - {type: lin, to: [1519.7, 300, 1500, 0, 45, 0]}
controller: {preset: consistent}
# The KR300's gear friction needs 4 integration steps per 125 us.
simulation: {velocity_feedforward: 0, torque_feedforward: 0, fine_interpolation: true, settle_time: 0.3, substeps: 4}
