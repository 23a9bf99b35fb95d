# The KUKA KR300 R2500 ultra's published controller (Weigand et al. 2021; data/kuka-kr300/
# kr300-model.yaml "controller") as servoarm's cascade represents it, for `servoarm replay`.
#
# Published: a parallel PD on the joint angles plus a torque feedforward, motor side,
#   tau_motor = tau_ff + K_vel_eff (qd_ref - qd) + K_pos_eff (q_ref - q),
#   K_pos_eff = K_pos 180/pi = 572.96 Nm/rad, K_vel_eff = G K_vel k_T / (2 pi sqrt 2),
#   K_pos = 10, K_vel = [20, 20, 20, 1.8, 1.8, 1.8], no integral action, at 0.8 ms.
# servoarm's cascade with a P-only speed controller (speed_rule magnitude, no setpoint filter)
# and velocity feedforward 1 gives tau = K_P (K_v G (q_ref - q) + G (qd_ref - qd)) + tau_ff, the
# same law with
#   K_P = K_vel_eff / G = K_vel k_T / (2 pi sqrt 2)   [Nm s/rad, motor side]
#   K_v = K_pos_eff / K_vel_eff                        [1/s]
# `servoarm replay` adds the speed feedforward and the model's full motor torque of the
# reference as tau_ff, as the authors compute it.
# What the cascade cannot represent: the published loop runs both gains at 0.8 ms on the same
# sample; servoarm's position loop runs at the robot file's T_Ax (4 ms, the recordings' rate)
# and its speed loop at T_An (125 us), each with one sample of dead time, and the current loop
# adds its first-order lag T_Ei (the source models none). The source itself warns that this law
# does not reproduce the recorded torques from the recorded errors: the real drive cascade is
# not documented (kr300-model.yaml controller.caveat).
format: servoarm-controller/1
controller:
  speed_rule: magnitude
  axes:
    - {K_v: 0.5475418016919044, K_P: 4.073931330610906, T_Gn: 0}
    - {K_v: 0.5036373085374269, K_P: 4.253994593842326, T_Gn: 0}
    - {K_v: 0.5337662058400057, K_P: 4.253994593842326, T_Gn: 0}
    - {K_v: 9.07681757564324,   K_P: 0.28562535130084193, T_Gn: 0}
    - {K_v: 8.371524318076366,  K_P: 0.28562535130084193, T_Gn: 0}
    - {K_v: 12.998548098102884, K_P: 0.2856253513008419, T_Gn: 0}
sources:
  controller: Weigand et al., Robot_Identification 9e403c07, para.K_pos, para.K_vel, para.k_T and the gain formulas of ident_functions (data/kuka-kr300/kr300-model.yaml controller)
