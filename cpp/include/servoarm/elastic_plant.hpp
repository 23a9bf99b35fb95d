// The mechanics that the simulator integrates when a robot has elastic joints (elasticity.hpp)
// or a process wrench acts at its TCP: the state of the link and motor sides, their
// accelerations, the substeps that the stiffest joint needs, and the state at rest to start from.
//
// Units: s, rad, rad/s, Nm, N. Motor angles are joint-side (theta = motor angle / gear ratio).
#pragma once

#include <string>

#include "servoarm/dynamics.hpp"

namespace servoarm {

/// Link angles q and speeds v, motor angles theta and speeds omega over the gear ratio. On a
/// rigid axis theta = q and omega = v.
struct PlantState {
    Vector6d q = Vector6d::Zero(), v = Vector6d::Zero(), theta = Vector6d::Zero(), omega = Vector6d::Zero();
};

/// Link and motor accelerations [rad/s^2]; on a rigid axis alpha = a.
struct PlantRates {
    Vector6d a = Vector6d::Zero(), alpha = Vector6d::Zero();
};

/// The accelerations of the plant under motor torques tau_motor [Nm, at the gearbox inputs] and,
/// if `wrench` is not null, a wrench at the TCP [N, Nm; world frame, the moment about the TCP]
/// that acts on the joints as J(q)^T w. Rigid axes carry their rotor on the joint; an elastic axis'
/// rotor moves on its own: G^2 J_rotor alpha = G (tau_motor - f(G omega)) - tau_s.
PlantRates plant_rates(Dynamics& dynamics, const PlantState& s, const Vector6d& tau_motor, const Vector6d* wrench);

/// One semi-implicit Euler step h [s] under held motor torques [Nm] (and wrench): speeds first,
/// then angles with the new speeds, the elastic axes' gear friction linearly implicit. Returns
/// the link accelerations of the step.
Vector6d plant_euler_step(Dynamics& dynamics, PlantState& s, double h, const Vector6d& tau_motor,
                          const Vector6d* wrench);

/// One classic Runge-Kutta step h [s] with the motor torques at its start, middle and end.
/// Returns the link accelerations at its start.
Vector6d plant_rk4_step(Dynamics& dynamics, PlantState& s, double h, const Vector6d& tau_start,
                        const Vector6d& tau_middle, const Vector6d& tau_end, const Vector6d* wrench);

/// The spring torques tau_s [Nm] of the elastic axes (0 on rigid ones).
Vector6d spring_torques(const std::array<Drive, kJoints>& drives, const PlantState& s);

/// On the rigid axes the motor follows the link: theta = q, omega = v.
void couple_rigid_axes(const std::array<Drive, kJoints>& drives, PlantState& s);

/// What limits the integration step: the highest rate [1/s] of the linearised elastic robot at
/// one pose (the largest undamped natural frequency of link and motor masses against the joint
/// springs, or the largest damping rate d (1/m_link + 1/m_motor) if higher), and the elastic axis
/// (0-based) whose own two-mass estimate is highest, with that estimate's frequency [rad/s].
struct StiffestJoint {
    double rate = 0.0;
    int axis = -1;
    double axis_frequency = 0.0;
    double link_inertia = 0.0;   ///< 1 / (M^-1)_ii of that axis [kg m^2]
    double motor_inertia = 0.0;  ///< G^2 J_rotor of that axis [kg m^2]
};

/// The StiffestJoint at q; with explicit_friction (RK4) the decay rate G^2 f'_max / m_link of a
/// link-side gear friction counts too (the semi-implicit Euler takes it implicitly). Throws
/// std::invalid_argument naming the axis if an elastic joint has no link-side inertia at q (a
/// singular mass matrix: no step can integrate it).
StiffestJoint stiffest_joint(Dynamics& dynamics, const Vector6d& q, bool explicit_friction);

/// The largest h * rate for which an integrator stays accurate on the springs: 0.15 for the
/// semi-implicit Euler (its frequency error (h w)^2 / 24 stays below 0.1 %, and it adds no damping),
/// 0.3 for RK4 (frequency error (h w)^4 / 120 below 1e-4, numerical damping below 1e-4 per period).
double step_rate_limit(bool rk4);

/// The state at rest at the targets q_target [rad] with the springs carrying the joint torques
/// `held` [Nm] (the holding torques, less what a wrench takes), or deflected by `deflection`
/// [rad] (theta - q) if not null: the encoder that closes each position loop reads its target
/// (the motor angle, or the link angle with link feedback), and the other side is deflected.
PlantState rest_state(const std::array<Drive, kJoints>& drives, const Vector6d& q_target, const Vector6d& held,
                      const Vector6d* deflection);

}  // namespace servoarm
