#include "servoarm/kinematics.hpp"

#include <cmath>

#include "sincos_pair.hpp"

namespace servoarm {

namespace {

Eigen::Isometry3d dh_transform(const DHRow& row, double theta, double ca, double sa) {
    const double ct = std::cos(theta + row.theta_offset);
    const double st = std::sin(theta + row.theta_offset);
    Eigen::Isometry3d t;
    t.matrix() << ct, -st * ca, st * sa, row.a * ct, st, ct * ca, -ct * sa, row.a * st, 0.0, sa, ca, row.d, 0.0, 0.0,
        0.0, 1.0;
    return t;
}

// Frame T (rotation rot, origin p) times the DH link of `row` at a joint whose DH angle has the
// cosine ct and sine st, in place: R Rz(theta) Rx(alpha) acts on columns only, and the origin moves
// by R (a cos, a sin, d). About half the arithmetic of a general product of two transforms.
void append_link(Eigen::Matrix3d& rot, Eigen::Vector3d& p, const DHRow& row, double ct, double st, double ca,
                 double sa) {
    const Eigen::Vector3d x = ct * rot.col(0) + st * rot.col(1);
    const Eigen::Vector3d y = ct * rot.col(1) - st * rot.col(0);
    p += row.a * x + row.d * rot.col(2);
    rot.col(0) = x;
    rot.col(1) = ca * y + sa * rot.col(2);
    rot.col(2) = ca * rot.col(2) - sa * y;
}

}  // namespace

DHChain::DHChain(const std::array<DHRow, kJoints>& rows, const Eigen::Isometry3d& base, const Eigen::Isometry3d& tool)
    : rows_(rows), base_(base), tool_(tool) {
    for (int i = 0; i < kJoints; ++i) {
        cos_alpha_[i] = std::cos(rows[i].alpha);
        sin_alpha_[i] = std::sin(rows[i].alpha);
    }
}

Eigen::Isometry3d DHChain::link(int i, double theta) const {
    return dh_transform(rows_[i], theta, cos_alpha_[i], sin_alpha_[i]);
}

DHChain::Turns DHChain::turns(const Vector6d& q) const {
    std::array<double, kJoints> theta;
    for (int i = 0; i < kJoints; ++i) theta[i] = q[i] + rows_[i].theta_offset;
    Turns t;
    sincos_each<kJoints>(theta.data(), t.sin.data(), t.cos.data());
    return t;
}

Eigen::Isometry3d DHChain::tcp(const Vector6d& q) const {
    const Turns t = turns(q);
    Eigen::Matrix3d rot = base_.linear();
    Eigen::Vector3d p = base_.translation();
    for (int i = 0; i < kJoints; ++i) append_link(rot, p, rows_[i], t.cos[i], t.sin[i], cos_alpha_[i], sin_alpha_[i]);
    Eigen::Isometry3d flange;
    flange.linear() = rot;
    flange.translation() = p;
    flange.makeAffine();
    return flange * tool_;
}

std::array<Eigen::Isometry3d, kJoints + 2> DHChain::frames(const Vector6d& q) const {
    const Turns t = turns(q);
    std::array<Eigen::Isometry3d, kJoints + 2> out;
    out[0] = base_;
    Eigen::Matrix3d rot = base_.linear();
    Eigen::Vector3d p = base_.translation();
    for (int i = 0; i < kJoints; ++i) {
        append_link(rot, p, rows_[i], t.cos[i], t.sin[i], cos_alpha_[i], sin_alpha_[i]);
        out[i + 1].linear() = rot;
        out[i + 1].translation() = p;
        out[i + 1].makeAffine();
    }
    out[kJoints + 1] = out[kJoints] * tool_;
    return out;
}

Matrix6d DHChain::jacobian(const Vector6d& q) const {
    const auto f = frames(q);
    const Eigen::Vector3d p_tcp = f[kJoints + 1].translation();
    Matrix6d j;
    // Joint i turns about z of DH frame i-1 (frames[i]), through that frame's origin.
    for (int i = 0; i < kJoints; ++i) {
        const Eigen::Vector3d z = f[i].linear().col(2);
        j.block<3, 1>(0, i) = z.cross(p_tcp - f[i].translation());
        j.block<3, 1>(3, i) = z;
    }
    return j;
}

}  // namespace servoarm
