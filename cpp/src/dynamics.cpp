// The only translation unit of the library that includes Pinocchio.
#include "servoarm/dynamics.hpp"

#include "pinocchio_chain.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/energy.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

#include <cmath>
#include <stdexcept>
#include <string>

namespace servoarm {
namespace {

/// The fixed part of DH row i: Rz(theta_offset) Tz(d) Tx(a) Rx(alpha), i.e. the row at theta = 0.
pinocchio::SE3 fixed_part(const DHChain& chain, int i) {
    const Eigen::Isometry3d t = chain.link(i, 0.0);
    return pinocchio::SE3(t.linear(), t.translation());
}

pinocchio::Inertia to_pinocchio(const RigidBodyInertia& b) {
    return pinocchio::Inertia(b.mass, b.com, pinocchio::Symmetric3(b.inertia));
}

/// CRBA fills the upper triangle only: the whole symmetric matrix.
Matrix6d full_mass_matrix(const pinocchio::Model& model, pinocchio::Data& data, const Vector6d& q) {
    pinocchio::crba(model, data, q);
    Matrix6d mass = data.M;
    mass.triangularView<Eigen::StrictlyLower>() = mass.transpose().triangularView<Eigen::StrictlyLower>();
    return mass;
}

void check_elasticity(const JointElasticity& e, double rotor_inertia, int i) {
    const std::string axis = "drive " + std::to_string(i + 1) + ": ";
    if (!(e.stiffness >= 0.0 && e.damping >= 0.0 && e.backlash >= 0.0) || !std::isfinite(e.stiffness + e.damping + e.backlash))
        throw std::invalid_argument(axis + "stiffness, damping and backlash must be finite and >= 0 (stiffness 0: rigid)");
    if (e.elastic() && !(rotor_inertia > 0.0))
        throw std::invalid_argument(axis + "an elastic joint needs a rotor inertia > 0");
    if (e.link_feedback && !e.elastic())
        throw std::invalid_argument(axis + "link feedback needs an elastic joint (stiffness > 0)");
}

}  // namespace

ChainDynamics chain_dynamics_of(const pinocchio::Model& model) {
    bool chain = model.njoints == kJoints + 1;
    for (int i = 1; chain && i <= kJoints; ++i)
        chain = model.parents[i] == pinocchio::JointIndex(i - 1) && model.joints[i].shortname() == "JointModelRZ";
    if (!chain) throw std::invalid_argument("chain dynamics: the model is not a chain of six revolute z joints");
    std::array<JointPlacement, kJoints> joints;
    std::array<SpatialInertia, kJoints> bodies;
    for (int i = 0; i < kJoints; ++i) {
        const pinocchio::SE3& placement = model.jointPlacements[i + 1];
        joints[i] = JointPlacement{placement.rotation(), placement.translation()};
        const pinocchio::Inertia& body = model.inertias[i + 1];
        // Pinocchio's 6x6 inertia is in (linear, angular) order: its angular block is about the origin.
        bodies[i] = SpatialInertia{body.mass(), body.mass() * body.lever(), body.matrix().bottomRightCorner<3, 3>()};
    }
    return ChainDynamics(joints, bodies, model.armature, model.gravity.linear());
}

double GearFriction::torque(double w) const {
    // The simulator calls this for every axis at every step: a term without its coefficient is
    // left out (its exp or tanh costs more than the rest of the law; the sum is the same).
    double t = offset + viscous * w;
    if (coulomb != 0.0 || stribeck != 0.0) {
        const double breakaway =
            stribeck != 0.0 ? coulomb + stribeck * std::exp(-(w / stribeck_speed) * (w / stribeck_speed)) : coulomb;
        t += breakaway * std::tanh(w / smoothing_speed);
    }
    if (second_coulomb != 0.0) t += second_coulomb * std::tanh(w / second_smoothing_speed);
    return t;
}

double GearFriction::max_slope() const {
    return viscous + (coulomb + stribeck) / smoothing_speed + second_coulomb / second_smoothing_speed;
}

double SpringBalancer::tension(double length) const {
    if (law == kLinear) return stiffness * (length - free_length);
    return gas_charge * piston_area / (gas_volume - piston_area * (length - reference_length));
}

double SpringBalancer::energy(double length) const {
    if (law == kLinear) return 0.5 * stiffness * (length - free_length) * (length - free_length);
    return gas_charge * std::log(gas_volume / (gas_volume - piston_area * (length - reference_length)));
}

// Two copies of the model: the link side without rotors, and the motor side whose armature
// holds the reflected rotor inertias G^2 J_rotor (Pinocchio's RNEA, CRBA and ABA all add it).
// A third copy for elastic joints holds the armature of the rigid axes only. The forward
// dynamics run on the chain dynamics of each (chain_dynamics.hpp), rebuilt whenever a model changes.
struct Dynamics::Impl {
    pinocchio::Model model, motor_model, elastic_model;
    pinocchio::Data data, elastic_data;  // (the motor model's forward dynamics need none)
    ChainDynamics chain, motor_chain, elastic_chain;
    std::array<pinocchio::Inertia, kJoints> links;  // in the joint frames
    pinocchio::SE3 flange;                          // joint-6 frame -> DH frame 6

    Impl(const pinocchio::Model& link_side, const pinocchio::Model& motor_side, const pinocchio::Model& elastic)
        : model(link_side), motor_model(motor_side), elastic_model(elastic), data(model), elastic_data(elastic_model),
          chain(chain_dynamics_of(model)), motor_chain(chain_dynamics_of(motor_model)),
          elastic_chain(chain_dynamics_of(elastic_model)) {}
};

// Joint i of the model turns about z of the frame L_i = DH frame (i-1) * Rz(theta_i); DH frame i
// is then L_i * fixed_part(i). So joint i sits at fixed_part(i-1) in its parent (the base
// transform for joint 1), and the inertia of DH link i, given in DH frame i, is carried into
// L_i by fixed_part(i).
Dynamics::Dynamics(const DHChain& chain, const std::array<RigidBodyInertia, kJoints>& links,
                   const Eigen::Vector3d& gravity, const std::array<Drive, kJoints>& drives,
                   const SpringBalancer& balancer)
    : chain_(chain), drives_(drives), balancer_(balancer) {
    if (balancer.enabled && balancer.law == SpringBalancer::kGas) {
        // Axis 2 turns the link-2 point about z of DH frame 1: the longest cylinder has both
        // points on the same side of the axis. Its gas must not be compressed to nothing there.
        const Eigen::Vector3d b = chain.link(1, 0.0) * balancer.point_on_link2, &a = balancer.point_on_link1;
        const double longest = std::hypot(std::hypot(a.x(), a.y()) + std::hypot(b.x(), b.y()), a.z() - b.z());
        if (!(balancer.piston_area > 0.0 && balancer.gas_charge > 0.0 &&
              balancer.gas_volume - balancer.piston_area * (longest - balancer.reference_length) > 0.0))
            throw std::invalid_argument("gas balancer: the piston area and the gas charge must be positive, and the "
                                        "gas volume must stay positive up to the longest cylinder length " +
                                        std::to_string(longest) + " m");
    }
    pinocchio::Model model;
    pinocchio::JointIndex parent = 0;
    pinocchio::SE3 placement(chain.base().linear(), chain.base().translation());
    std::array<pinocchio::Inertia, kJoints> in_joint_frames;
    for (int i = 0; i < kJoints; ++i) {
        parent = model.addJoint(parent, pinocchio::JointModelRZ(), placement, "joint_" + std::to_string(i + 1));
        placement = fixed_part(chain, i);
        in_joint_frames[i] = placement.act(to_pinocchio(links[i]));
        model.appendBodyToJoint(parent, in_joint_frames[i], pinocchio::SE3::Identity());
    }
    model.gravity = pinocchio::Motion(gravity, Eigen::Vector3d::Zero());
    model.armature.setZero();
    pinocchio::Model motor_model = model;
    for (int i = 0; i < kJoints; ++i) {
        const Drive& d = drives[i];
        if (!(d.gear_ratio != 0.0) || !(d.rotor_inertia >= 0.0))
            throw std::invalid_argument("drive " + std::to_string(i + 1) + ": gear ratio must be non-zero and rotor "
                                        "inertia non-negative");
        motor_model.armature[i] = d.gear_ratio * d.gear_ratio * d.rotor_inertia;
        check_elasticity(d.elasticity, d.rotor_inertia, i);
    }
    pinocchio::Model elastic_model = motor_model;
    for (int i = 0; i < kJoints; ++i)
        if (drives[i].elasticity.elastic()) elastic_model.armature[i] = 0.0;
    impl_ = std::make_unique<Impl>(model, motor_model, elastic_model);
    impl_->links = in_joint_frames;
    impl_->flange = placement;
}

Dynamics::~Dynamics() = default;

void Dynamics::set_payload(const RigidBodyInertia& payload) {
    Impl& m = *impl_;
    m.model.inertias[kJoints] = m.links[kJoints - 1];
    if (payload.mass > 0.0) m.model.inertias[kJoints] += m.flange.act(to_pinocchio(payload));
    m.motor_model.inertias[kJoints] = m.model.inertias[kJoints];
    m.elastic_model.inertias[kJoints] = m.model.inertias[kJoints];
    m.chain = chain_dynamics_of(m.model);
    m.motor_chain = chain_dynamics_of(m.motor_model);
    m.elastic_chain = chain_dynamics_of(m.elastic_model);
}

Vector6d Dynamics::balancer_torque(const Vector6d& q) const {
    Vector6d tau = Vector6d::Zero();
    if (!balancer_.enabled) return tau;
    // Positions in DH frame 1, whose origin lies on axis 2 and whose z is axis 2.
    const Eigen::Vector3d b = chain_.link(1, q[1]) * balancer_.point_on_link2;
    const Eigen::Vector3d d = b - balancer_.point_on_link1;
    const double length = d.norm();
    if (length <= 0.0) return tau;
    const Eigen::Vector3d force_on_b = -balancer_.tension(length) * d / length;
    tau[1] = b.cross(force_on_b).z();
    return tau;
}

Vector6d Dynamics::inverse_dynamics(const Vector6d& q, const Vector6d& v, const Vector6d& a) {
    return pinocchio::rnea(impl_->model, impl_->data, q, v, a) - balancer_torque(q);
}

Vector6d Dynamics::forward_dynamics(const Vector6d& q, const Vector6d& v, const Vector6d& tau) {
    return impl_->chain.forward_dynamics(q, v, tau + balancer_torque(q));
}

Matrix6d Dynamics::mass_matrix(const Vector6d& q) { return full_mass_matrix(impl_->model, impl_->data, q); }

Vector6d Dynamics::holding_torque(const Vector6d& q) {
    return pinocchio::computeGeneralizedGravity(impl_->model, impl_->data, q) - balancer_torque(q);
}

double Dynamics::kinetic_energy(const Vector6d& q, const Vector6d& v) {
    return pinocchio::computeKineticEnergy(impl_->model, impl_->data, q, v);
}

double Dynamics::potential_energy(const Vector6d& q) {
    double spring = 0.0;
    if (balancer_.enabled) {
        const Eigen::Vector3d b = chain_.link(1, q[1]) * balancer_.point_on_link2;
        spring = balancer_.energy((b - balancer_.point_on_link1).norm());
    }
    return pinocchio::computePotentialEnergy(impl_->model, impl_->data, q) + spring;
}

Vector6d Dynamics::motor_torque(const Vector6d& q, const Vector6d& v, const Vector6d& a) {
    const Vector6d tau_joint = inverse_dynamics(q, v, a);
    Vector6d tau;
    for (int i = 0; i < kJoints; ++i) {
        const Drive& d = drives_[i];
        const double w = d.gear_ratio * v[i];
        tau[i] = tau_joint[i] / d.gear_ratio + d.rotor_inertia * d.gear_ratio * a[i] + d.friction.torque(w);
    }
    return tau;
}

Vector6d Dynamics::forward_dynamics_motor(const Vector6d& q, const Vector6d& v, const Vector6d& tau_motor) {
    // (M + diag(G^2 J_rotor)) a + h(q, v) = G (tau_motor - friction): the chain's ABA with armature.
    Vector6d tau = balancer_torque(q);
    for (int i = 0; i < kJoints; ++i) {
        const Drive& d = drives_[i];
        tau[i] += d.gear_ratio * (tau_motor[i] - d.friction.torque(d.gear_ratio * v[i]));
    }
    return impl_->motor_chain.forward_dynamics(q, v, tau);
}

Vector6d Dynamics::forward_dynamics_elastic(const Vector6d& q, const Vector6d& v, const Vector6d& tau) {
    return impl_->elastic_chain.forward_dynamics(q, v, tau + balancer_torque(q));
}

Matrix6d Dynamics::mass_matrix_elastic(const Vector6d& q) {
    return full_mass_matrix(impl_->elastic_model, impl_->elastic_data, q);
}

bool Dynamics::any_elastic() const {
    for (const Drive& d : drives_)
        if (d.elasticity.elastic()) return true;
    return false;
}

}  // namespace servoarm
