# Column map of the time series that `servoarm run` writes (timeseries.csv / .parquet): the
# twin's own log read like a measurement, for example to identify a robot from a simulated run
# (docs/identification.md). The twin's joint angles are servoarm's DH joint angles already.
format: servoarm-columns/1
name: servoarm-timeseries
description: servoarm run's time series (docs/job-files.md), SI units.
time: t_s
axes:
  - {axis: 1, angle: {link: q1_rad}, speed: {link: qd1_rad_s}, torque: {column: motor_torque1_Nm, side: motor},
     reference: {angle: q_target1_rad, speed: qd_target1_rad_s, acceleration: qdd_target1_rad_s2}}
  - {axis: 2, angle: {link: q2_rad}, speed: {link: qd2_rad_s}, torque: {column: motor_torque2_Nm, side: motor},
     reference: {angle: q_target2_rad, speed: qd_target2_rad_s, acceleration: qdd_target2_rad_s2}}
  - {axis: 3, angle: {link: q3_rad}, speed: {link: qd3_rad_s}, torque: {column: motor_torque3_Nm, side: motor},
     reference: {angle: q_target3_rad, speed: qd_target3_rad_s, acceleration: qdd_target3_rad_s2}}
  - {axis: 4, angle: {link: q4_rad}, speed: {link: qd4_rad_s}, torque: {column: motor_torque4_Nm, side: motor},
     reference: {angle: q_target4_rad, speed: qd_target4_rad_s, acceleration: qdd_target4_rad_s2}}
  - {axis: 5, angle: {link: q5_rad}, speed: {link: qd5_rad_s}, torque: {column: motor_torque5_Nm, side: motor},
     reference: {angle: q_target5_rad, speed: qd_target5_rad_s, acceleration: qdd_target5_rad_s2}}
  - {axis: 6, angle: {link: q6_rad}, speed: {link: qd6_rad_s}, torque: {column: motor_torque6_Nm, side: motor},
     reference: {angle: q_target6_rad, speed: qd_target6_rad_s, acceleration: qdd_target6_rad_s2}}
sources:
  columns: docs/job-files.md (the time series' columns)
