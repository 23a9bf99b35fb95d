// Rigid-body dynamics of the six-joint chain on Pinocchio, with drives (motor, gear, friction)
// and an optional spring balancer on axis 2: an immutable DynamicsModel, and a Dynamics workspace
// per thread that carries the payload.
//
// Units: kg, m, s, rad, N, Nm. Joint quantities are DH joint angles and their derivatives;
// motor quantities are at the gearbox input: q_motor = gear_ratio * q_joint.
// Pinocchio is included by dynamics.cpp only (one slow translation unit).
#pragma once

#include <array>
#include <memory>

#include "servoarm/elasticity.hpp"
#include "servoarm/kinematics.hpp"

namespace servoarm {

/// Mass properties of a rigid body: mass [kg], centre of mass [m] and the inertia tensor about
/// the centre of mass [kg m^2], both in the body's reference frame.
struct BodyInertia {
    double mass = 0.0;
    Eigen::Vector3d com = Eigen::Vector3d::Zero();
    Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
};

/// Friction of a gear stage, as a torque at the motor side [Nm] against the motor speed w [rad/s]:
/// offset + viscous * w + (coulomb + stribeck * exp(-(w / stribeck_speed)^2)) * tanh(w / smoothing_speed)
///        + second_coulomb * tanh(w / second_smoothing_speed).
/// The offset (direction-independent) makes the law asymmetric; the second tanh term is a second,
/// usually sharper, Coulomb-like step (as in the KUKA KR300's published law).
struct GearFriction {
    double viscous = 0.0;                 ///< [Nm s/rad]
    double coulomb = 0.0;                 ///< [Nm]
    double stribeck = 0.0;                ///< extra breakaway torque [Nm]
    double stribeck_speed = 1.0;          ///< [rad/s]
    double smoothing_speed = 0.1;         ///< width of the smooth zero crossing [rad/s]
    double offset = 0.0;                  ///< constant part [Nm]
    double second_coulomb = 0.0;          ///< [Nm]
    double second_smoothing_speed = 1.0;  ///< [rad/s]

    /// Friction torque [Nm] at motor speed w [rad/s].
    double torque(double w) const;
    /// The law's largest slope d torque / d w [Nm s/rad] (at w = 0), which bounds the step an
    /// explicit integrator can take.
    double max_slope() const;
};

/// One axis drive: motor and gear.
struct Drive {
    double gear_ratio = 1.0;       ///< q_motor / q_joint
    double rotor_inertia = 0.0;    ///< motor rotor (and gear input) inertia [kg m^2]
    double torque_constant = 1.0;  ///< K_m [Nm/A]
    double max_current = 0.0;      ///< [A]
    double max_torque = 0.0;       ///< motor side [Nm]
    double max_speed = 0.0;        ///< motor side [rad/s]
    GearFriction friction;
    JointElasticity elasticity;  ///< the gear's compliance; rigid by default
};

/// A spring between a point fixed to link 1 and a point fixed to link 2, balancing axis 2.
/// kLinear: force stiffness * (length - free_length). kGas: a gas-loaded cylinder whose gas is
/// compressed as it extends (isothermal), tension = gas_charge * piston_area /
/// (gas_volume - piston_area * (length - reference_length)), gas_charge = p V [J].
struct SpringBalancer {
    enum Law { kLinear = 0, kGas = 1 };
    bool enabled = false;
    Eigen::Vector3d point_on_link1 = Eigen::Vector3d::Zero();  ///< in DH frame 1 [m]
    Eigen::Vector3d point_on_link2 = Eigen::Vector3d::Zero();  ///< in DH frame 2 [m]
    double stiffness = 0.0;                                    ///< [N/m]
    double free_length = 0.0;                                  ///< length at zero force [m]; below it the spring pushes
    Law law = kLinear;
    double piston_area = 0.0;       ///< effective (annular) piston area [m^2]
    double gas_volume = 0.0;        ///< gas volume at reference_length [m^3]
    double reference_length = 0.0;  ///< [m]
    double gas_charge = 0.0;        ///< p V of the gas (Z R_s T m) [J]

    /// The pulling force [N] at the given length [m] between the two points.
    double tension(double length) const;
    /// The stored energy [J] at that length (zero at free_length, or at reference_length).
    double energy(double length) const;
};

/// The multi-body model of one robot, immutable once built (like Pinocchio's Model): the DH
/// chain, the links' inertias, gravity, the drives and the balancer. The computations run in a
/// Dynamics workspace built on it; one model serves any number of workspaces, on any threads.
class DynamicsModel {
public:
    /// links[i]: inertia of DH link i+1 in DH frame i+1; gravity [m/s^2] in the world frame.
    /// Throws std::invalid_argument for a non-finite value, a zero gear ratio or a negative
    /// rotor inertia.
    DynamicsModel(const DHChain& chain, const std::array<BodyInertia, kJoints>& links, const Eigen::Vector3d& gravity,
                  const std::array<Drive, kJoints>& drives, const SpringBalancer& balancer);
    ~DynamicsModel();
    DynamicsModel(const DynamicsModel&) = delete;
    DynamicsModel& operator=(const DynamicsModel&) = delete;

    const DHChain& chain() const { return chain_; }
    const std::array<BodyInertia, kJoints>& links() const { return links_; }
    const Eigen::Vector3d& gravity() const { return gravity_; }
    const std::array<Drive, kJoints>& drives() const { return drives_; }
    const SpringBalancer& balancer() const { return balancer_; }

    /// Torque of the spring balancer on the joints (only axis 2 is non-zero).
    Vector6d balancer_torque(const Vector6d& q) const;
    /// Energy stored in the balancer (spring or gas) [J].
    double spring_energy(const Vector6d& q) const;
    /// Whether any drive has an elastic joint (elasticity.hpp).
    bool any_elastic() const;

private:
    friend class Dynamics;
    struct Impl;  // the Pinocchio models (dynamics.cpp)
    std::unique_ptr<Impl> impl_;
    DHChain chain_;
    std::array<BodyInertia, kJoints> links_;
    Eigen::Vector3d gravity_;
    std::array<Drive, kJoints> drives_;
    SpringBalancer balancer_;
};

/// A workspace on a DynamicsModel (like Pinocchio's Data), for one thread at a time: the model
/// with a payload at the flange, and Pinocchio's buffers. The model must outlive it.
class Dynamics {
public:
    /// The payload in the flange frame (DH frame 6); mass 0: none.
    explicit Dynamics(const DynamicsModel& model, const BodyInertia& payload = BodyInertia{});
    ~Dynamics();
    Dynamics(const Dynamics&) = delete;
    Dynamics& operator=(const Dynamics&) = delete;

    const DynamicsModel& model() const { return model_; }
    const BodyInertia& payload() const { return payload_; }
    const std::array<Drive, kJoints>& drives() const { return model_.drives(); }

    // -- link side: joint torques [Nm], without drives --------------------------------------
    /// Joint torques for motion (q, v, a): M(q) a + C(q, v) v + g(q) - balancer(q).
    Vector6d inverse_dynamics(const Vector6d& q, const Vector6d& v, const Vector6d& a);
    /// Joint accelerations [rad/s^2] under joint torques tau [Nm] (and the balancer).
    Vector6d forward_dynamics(const Vector6d& q, const Vector6d& v, const Vector6d& tau);
    Matrix6d mass_matrix(const Vector6d& q);
    /// Joint torques that hold the robot still at q: g(q) - balancer(q).
    Vector6d holding_torque(const Vector6d& q);
    /// Torque of the spring balancer on the joints (only axis 2 is non-zero).
    Vector6d balancer_torque(const Vector6d& q) const { return model_.balancer_torque(q); }
    double kinetic_energy(const Vector6d& q, const Vector6d& v);
    /// Gravity potential (zero at the world origin height) plus spring energy [J].
    double potential_energy(const Vector6d& q);

    // -- motor side: torques at the gearbox input [Nm] ---------------------------------------
    /// Motor torques for motion (q, v, a): the joint torque through the gear, the rotor
    /// inertia and the gear friction.
    Vector6d motor_torque(const Vector6d& q, const Vector6d& v, const Vector6d& a);
    /// Joint accelerations under motor torques, with rotor inertia and gear friction.
    Vector6d forward_dynamics_motor(const Vector6d& q, const Vector6d& v, const Vector6d& tau_motor);

    // -- elastic joints (elasticity.hpp): the link side with the rotors of the rigid axes only --
    /// Joint accelerations [rad/s^2] under joint torques tau [Nm] (and the balancer), with the
    /// reflected rotor inertias G^2 J_rotor of the rigid axes only: on an elastic axis the rotor
    /// is a mass of its own, behind the spring. With no elastic axis the same model as
    /// forward_dynamics_motor's.
    Vector6d forward_dynamics_elastic(const Vector6d& q, const Vector6d& v, const Vector6d& tau);
    /// The mass matrix [kg m^2] of that model (link side, rotors of the rigid axes).
    Matrix6d mass_matrix_elastic(const Vector6d& q);
    bool any_elastic() const { return model_.any_elastic(); }

private:
    struct Impl;  // the payload's Pinocchio models and their data (dynamics.cpp)
    const DynamicsModel& model_;
    BodyInertia payload_;
    std::unique_ptr<Impl> impl_;
};

}  // namespace servoarm
