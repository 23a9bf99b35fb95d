// The only translation unit of the library that includes Pinocchio.
#include "servoarm/dynamics.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/energy.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

#include <cmath>
#include <stdexcept>
#include <string>

#include "pinocchio_chain.hpp"

namespace servoarm {
namespace {

/// The fixed part of DH row i: Rz(theta_offset) Tz(d) Tx(a) Rx(alpha), i.e. the row at theta = 0.
pinocchio::SE3 fixed_part(const DHChain& chain, int i) {
    const Eigen::Isometry3d t = chain.link(i, 0.0);
    return pinocchio::SE3(t.linear(), t.translation());
}

pinocchio::Inertia to_pinocchio(const BodyInertia& b) {
    return pinocchio::Inertia(b.mass, b.com, pinocchio::Symmetric3(b.inertia));
}

void check_finite(bool finite, const std::string& what) {
    if (!finite) throw std::invalid_argument(what + " has a non-finite value");
}

bool finite(const BodyInertia& b) { return std::isfinite(b.mass) && b.com.allFinite() && b.inertia.allFinite(); }

bool finite(const Drive& d) {
    const GearFriction& f = d.friction;
    for (double x : {d.gear_ratio, d.rotor_inertia, d.torque_constant, d.max_current, d.max_torque, d.max_speed,
                     f.viscous, f.coulomb, f.stribeck, f.stribeck_speed, f.smoothing_speed, f.offset, f.second_coulomb,
                     f.second_smoothing_speed})
        if (!std::isfinite(x)) return false;
    return true;
}

bool finite(const SpringBalancer& b) {
    for (double x : {b.stiffness, b.free_length, b.piston_area, b.gas_volume, b.reference_length, b.gas_charge})
        if (!std::isfinite(x)) return false;
    return b.point_on_link1.allFinite() && b.point_on_link2.allFinite();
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
    if (!(e.stiffness >= 0.0 && e.damping >= 0.0 && e.backlash >= 0.0) ||
        !std::isfinite(e.stiffness + e.damping + e.backlash))
        throw std::invalid_argument(axis +
                                    "stiffness, damping and backlash must be finite and >= 0 (stiffness 0: rigid)");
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

// Three Pinocchio models: the link side without rotors, the motor side whose armature holds the
// reflected rotor inertias G^2 J_rotor (Pinocchio's RNEA, CRBA and ABA all add it), and for
// elastic joints one with the armature of the rigid axes only.
struct DynamicsModel::Impl {
    pinocchio::Model model, motor_model, elastic_model;
    std::array<pinocchio::Inertia, kJoints> links;  // in the joint frames
    pinocchio::SE3 flange;                          // joint-6 frame -> DH frame 6
};

// Joint i of the model turns about z of the frame L_i = DH frame (i-1) * Rz(theta_i); DH frame i
// is then L_i * fixed_part(i). So joint i sits at fixed_part(i-1) in its parent (the base
// transform for joint 1), and the inertia of DH link i, given in DH frame i, is carried into
// L_i by fixed_part(i).
DynamicsModel::DynamicsModel(const DHChain& chain, const std::array<BodyInertia, kJoints>& links,
                             const Eigen::Vector3d& gravity, const std::array<Drive, kJoints>& drives,
                             const SpringBalancer& balancer)
    : impl_(std::make_unique<Impl>()),
      chain_(chain),
      links_(links),
      gravity_(gravity),
      drives_(drives),
      balancer_(balancer) {
    for (int i = 0; i < kJoints; ++i) {
        check_finite(finite(links[i]), "link " + std::to_string(i + 1));
        check_finite(finite(drives[i]), "drive " + std::to_string(i + 1));
    }
    check_finite(gravity.allFinite(), "gravity");
    check_finite(finite(balancer), "balancer");
    if (balancer.enabled && balancer.law == SpringBalancer::kGas) {
        // Axis 2 turns the link-2 point about z of DH frame 1: the longest cylinder has both
        // points on the same side of the axis. Its gas must not be compressed to nothing there.
        const Eigen::Vector3d b = chain.link(1, 0.0) * balancer.point_on_link2, &a = balancer.point_on_link1;
        const double longest = std::hypot(std::hypot(a.x(), a.y()) + std::hypot(b.x(), b.y()), a.z() - b.z());
        if (!(balancer.piston_area > 0.0 && balancer.gas_charge > 0.0 &&
              balancer.gas_volume - balancer.piston_area * (longest - balancer.reference_length) > 0.0))
            throw std::invalid_argument(
                "gas balancer: the piston area and the gas charge must be positive, and the "
                "gas volume must stay positive up to the longest cylinder length " +
                std::to_string(longest) + " m");
    }
    pinocchio::Model& model = impl_->model;
    pinocchio::JointIndex parent = 0;
    pinocchio::SE3 placement(chain.base().linear(), chain.base().translation());
    for (int i = 0; i < kJoints; ++i) {
        parent = model.addJoint(parent, pinocchio::JointModelRZ(), placement, "joint_" + std::to_string(i + 1));
        placement = fixed_part(chain, i);
        impl_->links[i] = placement.act(to_pinocchio(links[i]));
        model.appendBodyToJoint(parent, impl_->links[i], pinocchio::SE3::Identity());
    }
    model.gravity = pinocchio::Motion(gravity, Eigen::Vector3d::Zero());
    model.armature.setZero();
    impl_->motor_model = model;
    for (int i = 0; i < kJoints; ++i) {
        const Drive& d = drives[i];
        if (!(d.gear_ratio != 0.0) || !(d.rotor_inertia >= 0.0))
            throw std::invalid_argument("drive " + std::to_string(i + 1) +
                                        ": gear ratio must be non-zero and rotor "
                                        "inertia non-negative");
        impl_->motor_model.armature[i] = d.gear_ratio * d.gear_ratio * d.rotor_inertia;
        check_elasticity(d.elasticity, d.rotor_inertia, i);
    }
    impl_->elastic_model = impl_->motor_model;
    for (int i = 0; i < kJoints; ++i)
        if (drives[i].elasticity.elastic()) impl_->elastic_model.armature[i] = 0.0;
    impl_->flange = placement;
}

DynamicsModel::~DynamicsModel() = default;

bool DynamicsModel::any_elastic() const {
    for (const Drive& d : drives_)
        if (d.elasticity.elastic()) return true;
    return false;
}

Vector6d DynamicsModel::balancer_torque(const Vector6d& q) const {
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

double DynamicsModel::spring_energy(const Vector6d& q) const {
    if (!balancer_.enabled) return 0.0;
    const Eigen::Vector3d b = chain_.link(1, q[1]) * balancer_.point_on_link2;
    return balancer_.energy((b - balancer_.point_on_link1).norm());
}

// The workspace's own copies of the three models, with the payload added to link 6, their data,
// and the chain dynamics of each (chain_dynamics.hpp), which the forward dynamics run on. The
// chains sit beside the models they are built from because the payload is the workspace's; their
// ABA needs no buffers (it works on the stack).
struct Dynamics::Impl {
    pinocchio::Model model, elastic_model;  // (the motor model serves its chain only)
    pinocchio::Data data, elastic_data;
    ChainDynamics chain, motor_chain, elastic_chain;

    Impl(const DynamicsModel::Impl& m, const pinocchio::Inertia& link6)
        : model(with_link6(m.model, link6)),
          elastic_model(with_link6(m.elastic_model, link6)),
          data(model),
          elastic_data(elastic_model),
          chain(chain_dynamics_of(model)),
          motor_chain(chain_dynamics_of(with_link6(m.motor_model, link6))),
          elastic_chain(chain_dynamics_of(elastic_model)) {}

    static pinocchio::Model with_link6(pinocchio::Model model, const pinocchio::Inertia& link6) {
        model.inertias[kJoints] = link6;
        return model;
    }

    /// Link 6 with the payload (given in the flange frame) merged into it.
    static pinocchio::Inertia link6_with(const DynamicsModel::Impl& m, const BodyInertia& payload) {
        pinocchio::Inertia link6 = m.links[kJoints - 1];
        if (payload.mass > 0.0) link6 += m.flange.act(to_pinocchio(payload));
        return link6;
    }
};

Dynamics::Dynamics(const DynamicsModel& model, const BodyInertia& payload) : model_(model), payload_(payload) {
    check_finite(finite(payload), "payload");
    impl_ = std::make_unique<Impl>(*model.impl_, Impl::link6_with(*model.impl_, payload));
}

Dynamics::~Dynamics() = default;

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
    const double spring = model_.spring_energy(q);
    return pinocchio::computePotentialEnergy(impl_->model, impl_->data, q) + spring;
}

Vector6d Dynamics::motor_torque(const Vector6d& q, const Vector6d& v, const Vector6d& a) {
    const Vector6d tau_joint = inverse_dynamics(q, v, a);
    Vector6d tau;
    for (int i = 0; i < kJoints; ++i) {
        const Drive& d = drives()[i];
        const double w = d.gear_ratio * v[i];
        tau[i] = tau_joint[i] / d.gear_ratio + d.rotor_inertia * d.gear_ratio * a[i] + d.friction.torque(w);
    }
    return tau;
}

Vector6d Dynamics::forward_dynamics_motor(const Vector6d& q, const Vector6d& v, const Vector6d& tau_motor) {
    // (M + diag(G^2 J_rotor)) a + h(q, v) = G (tau_motor - friction): the chain's ABA with armature.
    Vector6d tau = balancer_torque(q);
    for (int i = 0; i < kJoints; ++i) {
        const Drive& d = drives()[i];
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

}  // namespace servoarm
