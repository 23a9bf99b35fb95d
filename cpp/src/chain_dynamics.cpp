#include "servoarm/chain_dynamics.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "sincos_pair.hpp"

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
        const double off_orthonormal =
            (p.rotation.transpose() * p.rotation - Matrix3d::Identity()).cwiseAbs().maxCoeff();
        if (!p.translation.allFinite() || !(off_orthonormal <= 1e-9) || !(p.rotation.determinant() > 0.0))
            throw std::invalid_argument(joint +
                                        "the placement needs a finite translation and a rotation matrix "
                                        "(orthonormal to 1e-9, determinant 1)");
        const SpatialInertia& b = bodies[i];
        if (!(b.mass >= 0.0 && std::isfinite(b.mass)) || !b.first_moment.allFinite() || !b.rotational.allFinite())
            throw std::invalid_argument(joint +
                                        "the body needs a finite mass >= 0, first moment and rotational inertia");
        if (!(armature[i] >= 0.0 && std::isfinite(armature[i])))
            throw std::invalid_argument(joint + "the armature must be finite and >= 0, got " +
                                        std::to_string(armature[i]));
    }
    if (!gravity.allFinite()) throw std::invalid_argument("chain dynamics: gravity must be finite");
}

// Featherstone's ABA (Rigid Body Dynamics Algorithms, 2008, table 7.1) with each joint's
// quantities about its own frame's origin but in the world's orientation: joint i's motion
// subspace is then S = (z_i, 0), z_i its axis in the world, and a body's articulated inertia
// reaches its parent by a translation alone (the rotations happen once per body, in the
// outward pass, on its rigid-body inertia).
Vector6d ChainDynamics::forward_dynamics(const Vector6d& q, const Vector6d& v, const Vector6d& tau) const {
    // Per joint i: z its axis and d its origin from its parent's (world orientation); c its bias
    // acceleration V_i x S v[i]; I and (p_ang, p_lin) its articulated inertia and bias force;
    // U = I S, D = S^T I S + armature, u = tau - S^T p.
    std::array<Vector3d, kJoints> z, d, c_ang, c_lin, p_ang, p_lin, U_ang, U_lin;
    std::array<Articulated, kJoints> I;
    Vector6d inverse_D, u;

    // Outward: orientations, velocities (angular w, linear of the joint's origin), bias
    // accelerations, each body's own inertia and bias force v x* (I v).
    Matrix3d turn = Matrix3d::Identity();  // the parent's frame in the world
    Vector3d w = Vector3d::Zero(), lin = Vector3d::Zero();
    std::array<double, kJoints> sq, cq;
    sincos_each<kJoints>(q.data(), sq.data(), cq.data());
    for (int i = 0; i < kJoints; ++i) {
        d[i] = turn * joints_[i].translation;
        const Matrix3d fixed = turn * joints_[i].rotation;
        turn.col(0) = cq[i] * fixed.col(0) + sq[i] * fixed.col(1);  // fixed * Rz(q)
        turn.col(1) = cq[i] * fixed.col(1) - sq[i] * fixed.col(0);
        turn.col(2) = fixed.col(2);
        z[i] = fixed.col(2);
        lin += w.cross(d[i]);
        const Vector3d joint = v[i] * z[i];
        w += joint;
        c_ang[i] = w.cross(joint);
        c_lin[i] = lin.cross(joint);
        const SpatialInertia& b = bodies_[i];
        const Vector3d h = turn * b.first_moment;
        const Matrix3d A = turn * b.rotational * turn.transpose();
        const Vector3d momentum = b.mass * lin + w.cross(h);
        const Vector3d angular_momentum = A * w + h.cross(lin);
        p_ang[i] = w.cross(angular_momentum) + lin.cross(momentum);
        p_lin[i] = w.cross(momentum);
        I[i] = Articulated{A, cross_matrix(h), b.mass * Matrix3d::Identity()};
    }

    // Inward: each joint's articulated inertia and bias force, less what its own joint takes up,
    // carried to its parent's origin.
    for (int i = kJoints - 1; i >= 0; --i) {
        Articulated& a = I[i];
        U_ang[i] = a.A * z[i];
        U_lin[i] = a.B.transpose() * z[i];
        inverse_D[i] = 1.0 / (z[i].dot(U_ang[i]) + armature_[i]);
        u[i] = tau[i] - z[i].dot(p_ang[i]);
        if (i == 0) break;
        const Vector3d ua = inverse_D[i] * U_ang[i], ul = inverse_D[i] * U_lin[i];
        a.A.noalias() -= ua * U_ang[i].transpose();
        a.B.noalias() -= ua * U_lin[i].transpose();
        a.C.noalias() -= ul * U_lin[i].transpose();
        const Vector3d f_ang = p_ang[i] + a.A * c_ang[i] + a.B * c_lin[i] + u[i] * ua;
        const Vector3d f_lin = p_lin[i] + a.B.transpose() * c_ang[i] + a.C * c_lin[i] + u[i] * ul;
        // From the origin at d to the parent's: n' = n + d x f and a = a' - d x alpha give
        // A - B R + R B^T - R C R, B + R C, C with R = [d]x.
        // B R has the rows b_k x d, R C the columns d x c_k, (R C) R the rows (R C)_k x d.
        Matrix3d BR, RC, RCR;
        for (int k = 0; k < 3; ++k) {
            BR.row(k) = a.B.row(k).transpose().cross(d[i]).transpose();
            RC.col(k) = d[i].cross(a.C.col(k));
        }
        for (int k = 0; k < 3; ++k) RCR.row(k) = RC.row(k).transpose().cross(d[i]).transpose();
        Articulated& parent = I[i - 1];
        parent.A += a.A - BR - BR.transpose() - RCR;
        parent.B += a.B + RC;
        parent.C += a.C;
        p_ang[i - 1] += f_ang + d[i].cross(f_lin);
        p_lin[i - 1] += f_lin;
    }

    // Outward: the accelerations, from the world's (gravity as a lift of the base).
    Vector6d acc;
    Vector3d alpha = Vector3d::Zero(), a = -gravity_;
    for (int i = 0; i < kJoints; ++i) {
        a += alpha.cross(d[i]) + c_lin[i];
        alpha += c_ang[i];
        acc[i] = inverse_D[i] * (u[i] - U_ang[i].dot(alpha) - U_lin[i].dot(a));
        alpha += acc[i] * z[i];
    }
    return acc;
}

}  // namespace servoarm
