#include "servoarm/chain_dynamics.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace servoarm {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

/// [r]x, the matrix of r x (.).
Matrix3d cross_matrix(const Vector3d& r) {
    Matrix3d m;
    m << 0.0, -r.z(), r.y(), r.z(), 0.0, -r.x(), -r.y(), r.x(), 0.0;
    return m;
}

/// An articulated-body inertia in 3x3 blocks about a frame's origin: the force it takes for a
/// spatial acceleration (alpha, a) is the moment n = A alpha + B a [Nm] and the force
/// f = B^T alpha + C a [N].
struct Articulated {
    Matrix3d A, B, C;
};

}  // namespace

ChainDynamics::ChainDynamics(const std::array<JointPlacement, kJoints>& joints,
                             const std::array<SpatialInertia, kJoints>& bodies, const Vector6d& armature,
                             const Eigen::Vector3d& gravity)
    : joints_(joints), bodies_(bodies), armature_(armature), gravity_(gravity) {
    for (int i = 0; i < kJoints; ++i) {
        const std::string joint = "chain dynamics, joint " + std::to_string(i + 1) + ": ";
        const JointPlacement& p = joints[i];
        const double off_orthonormal = (p.rotation.transpose() * p.rotation - Matrix3d::Identity()).cwiseAbs().maxCoeff();
        if (!p.translation.allFinite() || !(off_orthonormal <= 1e-9) || !(p.rotation.determinant() > 0.0))
            throw std::invalid_argument(joint + "the placement needs a finite translation and a rotation matrix "
                                        "(orthonormal to 1e-9, determinant 1)");
        const SpatialInertia& b = bodies[i];
        if (!(b.mass >= 0.0 && std::isfinite(b.mass)) || !b.first_moment.allFinite() || !b.rotational.allFinite())
            throw std::invalid_argument(joint + "the body needs a finite mass >= 0, first moment and rotational inertia");
        if (!(armature[i] >= 0.0 && std::isfinite(armature[i])))
            throw std::invalid_argument(joint + "the armature must be finite and >= 0, got " + std::to_string(armature[i]));
    }
    if (!gravity.allFinite()) throw std::invalid_argument("chain dynamics: gravity must be finite");
}

// Featherstone's ABA (Rigid Body Dynamics Algorithms, 2008, table 7.1) in each joint's own frame,
// with the motion subspace S = (e_z, 0): S^T X is the z row of X's angular part, X S the column.
Vector6d ChainDynamics::forward_dynamics(const Vector6d& q, const Vector6d& v, const Vector6d& tau) const {
    // Per joint i: E turns its frame into its parent's; c is its bias acceleration v_i x S v[i];
    // I and (p_ang, p_lin) its articulated inertia and bias force; U = I S, D = S^T I S +
    // armature, u = tau - S^T p.
    std::array<Matrix3d, kJoints> E;
    std::array<Vector3d, kJoints> c_ang, c_lin, p_ang, p_lin, U_ang, U_lin;
    std::array<Articulated, kJoints> I;
    Vector6d inverse_D, u;

    // Outward: the velocities (angular w, linear of the frame's origin), the bias accelerations,
    // each body's own inertia and bias force v x* (I v).
    Vector3d w = Vector3d::Zero(), lin = Vector3d::Zero();
    for (int i = 0; i < kJoints; ++i) {
        const Matrix3d& r0 = joints_[i].rotation;
        const double cq = std::cos(q[i]), sq = std::sin(q[i]);
        Matrix3d& e = E[i];  // rotation * Rz(q)
        e.col(0) = cq * r0.col(0) + sq * r0.col(1);
        e.col(1) = cq * r0.col(1) - sq * r0.col(0);
        e.col(2) = r0.col(2);
        lin = e.transpose() * (lin + w.cross(joints_[i].translation));
        w = e.transpose() * w;
        w.z() += v[i];
        c_ang[i] = v[i] * Vector3d(w.y(), -w.x(), 0.0);  // w x (e_z v[i])
        c_lin[i] = v[i] * Vector3d(lin.y(), -lin.x(), 0.0);
        const SpatialInertia& b = bodies_[i];
        const Vector3d momentum = b.mass * lin + w.cross(b.first_moment);
        const Vector3d angular_momentum = b.rotational * w + b.first_moment.cross(lin);
        p_ang[i] = w.cross(angular_momentum) + lin.cross(momentum);
        p_lin[i] = w.cross(momentum);
        I[i] = Articulated{b.rotational, cross_matrix(b.first_moment), b.mass * Matrix3d::Identity()};
    }

    // Inward: each joint's articulated inertia and bias force, less what its own joint takes up,
    // carried into the parent's frame.
    for (int i = kJoints - 1; i >= 0; --i) {
        Articulated& a = I[i];
        U_ang[i] = a.A.col(2);
        U_lin[i] = a.B.row(2).transpose();
        inverse_D[i] = 1.0 / (a.A(2, 2) + armature_[i]);
        u[i] = tau[i] - p_ang[i].z();
        if (i == 0) break;
        const Vector3d ua = inverse_D[i] * U_ang[i], ul = inverse_D[i] * U_lin[i];
        a.A.noalias() -= ua * U_ang[i].transpose();
        a.B.noalias() -= ua * U_lin[i].transpose();
        a.C.noalias() -= ul * U_lin[i].transpose();
        const Vector3d f_ang = p_ang[i] + a.A * c_ang[i] + a.B * c_lin[i] + u[i] * ua;
        const Vector3d f_lin = p_lin[i] + a.B.transpose() * c_ang[i] + a.C * c_lin[i] + u[i] * ul;
        // Into the parent's frame: turned by E, then moved from the origin at r to the parent's:
        // n' = n + r x f and a = a' - r x alpha give A - B R + R B^T - R C R, B + R C, C.
        const Matrix3d& e = E[i];
        const Vector3d& r = joints_[i].translation;
        const Matrix3d R = cross_matrix(r);
        const Matrix3d A = e * a.A * e.transpose(), B = e * a.B * e.transpose(), C = e * a.C * e.transpose();
        const Matrix3d BR = B * R;
        Articulated& parent = I[i - 1];
        parent.A += A - BR - BR.transpose() - R * C * R;
        parent.B += B + R * C;
        parent.C += C;
        const Vector3d f = e * f_lin;
        p_ang[i - 1] += e * f_ang + r.cross(f);
        p_lin[i - 1] += f;
    }

    // Outward: the accelerations, from the world's (gravity as a lift of the base).
    Vector6d acc;
    Vector3d alpha = Vector3d::Zero(), a = -gravity_;
    for (int i = 0; i < kJoints; ++i) {
        const Matrix3d& e = E[i];
        a = e.transpose() * (a + alpha.cross(joints_[i].translation)) + c_lin[i];
        alpha = e.transpose() * alpha + c_ang[i];
        acc[i] = inverse_D[i] * (u[i] - U_ang[i].dot(alpha) - U_lin[i].dot(a));
        alpha.z() += acc[i];
    }
    return acc;
}

}  // namespace servoarm
