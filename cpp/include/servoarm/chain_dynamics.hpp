// Forward dynamics of the chains servoarm builds: six revolute joints in series, each turning
// about the z axis of its own frame, with a rigid body on each joint, the reflected rotor
// inertias as armature, and gravity. Featherstone's articulated-body algorithm (ABA) written
// for this case in 3x3 blocks and 3-vectors: each joint's quantities are taken about its own
// origin in the world's orientation, so that its motion subspace is one rotation (axis, 0), its
// projections are a column of the articulated inertia, and the inertia reaches the parent by a
// translation alone (cross products); no 6x6 matrix is formed. It gives what pinocchio::aba gives
// on the same model (Pinocchio stays the oracle, cpp/tests/test_chain_dynamics.cpp), in about a
// third of its time, and needs no Pinocchio header: the simulator's hot loop calls it
// (Dynamics::forward_dynamics*; dynamics.cpp builds it from its Pinocchio model).
//
// Units: kg, m, s, rad, N, Nm. Spatial vectors in 3-vector pairs: (angular, linear).
#pragma once

#include <Eigen/Core>
#include <array>

#include "servoarm/kinematics.hpp"

namespace servoarm {

/// Where a joint's frame sits in its parent's frame (the previous joint's frame; the world for
/// joint 1) at joint angle 0: moved by `translation` [m], then turned by `rotation`. The joint
/// turns its frame about the frame's own z axis.
struct JointPlacement {
    Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
    Eigen::Vector3d translation = Eigen::Vector3d::Zero();
};

/// The inertia of the body a joint moves, in that joint's frame, about the frame's origin:
/// mass m [kg], first moment m c [kg m] (c: the centre of mass) and the rotational inertia about
/// the origin [kg m^2], I_com + m (|c|^2 1 - c c^T).
struct SpatialInertia {
    double mass = 0.0;
    Eigen::Vector3d first_moment = Eigen::Vector3d::Zero();
    Eigen::Matrix3d rotational = Eigen::Matrix3d::Zero();
};

/// A chain of six revolute joints, immutable once built; forward_dynamics is const and uses no
/// memory but its stack, so one chain serves any number of threads.
class ChainDynamics {
public:
    /// joints[i], bodies[i]: joint i+1 and the body it moves; armature[i] [kg m^2] is added to
    /// the joint's own inertia (the reflected rotor inertia G^2 J_rotor); gravity [m/s^2] in the
    /// world frame. Throws std::invalid_argument for a rotation that is not one (to 1e-9), a
    /// negative mass or armature, or a value that is not finite.
    ChainDynamics(const std::array<JointPlacement, kJoints>& joints, const std::array<SpatialInertia, kJoints>& bodies,
                  const Vector6d& armature, const Eigen::Vector3d& gravity);

    /// The joint accelerations a [rad/s^2] of (M(q) + diag(armature)) a + C(q, v) v + g(q) = tau
    /// at joint angles q [rad] and speeds v [rad/s] under joint torques tau [Nm].
    Vector6d forward_dynamics(const Vector6d& q, const Vector6d& v, const Vector6d& tau) const;

private:
    std::array<JointPlacement, kJoints> joints_;
    std::array<SpatialInertia, kJoints> bodies_;
    Vector6d armature_;
    Eigen::Vector3d gravity_;
};

}  // namespace servoarm
