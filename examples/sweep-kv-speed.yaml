# servoarm sweep examples/sweep-kv-speed.yaml --out kv-speed
# The issue's LIN (0.3 m along y at P1) with the position gain K_v of axis 1 against the path
# speed, each with and without a 50 kg payload: 5 x 3 x 2 = 30 runs, about 3 s on two cores.
format: servoarm-sweep/1
name: kv-speed
job:
  format: servoarm-job/1
  name: lin-test
  robot: comau-nj130
  task:
    units: {length: mm, angle: deg}
    angle_set: paper
    start: {pose: [1397.5, 0, 1346.9, 0, 90, 0], config: [-1, -1, 1]}
    limits: {path_speed: 500}
    moves:
      - {type: lin, to: [1397.5, 300, 1346.9, 0, 90, 0]}
  simulation: {velocity_feedforward: 1, torque_feedforward: 1, fine_interpolation: true, settle_time: 0.3}
  controller: {preset: consistent, axes: [{K_v: 30}, null, null, null, null, null]}
vary:
  - grid:
      controller.axes.0.K_v: [10, 20, 40, 60, 80]   # 1/s
      task.limits.path_speed: [250, 500, 1000]      # mm/s (the task's units)
  - zip:
      payload.mass: [0, 50]                         # kg
      payload.com: [[0, 0, 0.1], [0, 0, 0.1]]       # m, in the flange frame
plot_values: [max_distance_mm, max_orientation_deviation_deg, peak_motor_torque1_Nm]
