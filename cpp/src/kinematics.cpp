#include "servoarm/kinematics.hpp"

#include <cmath>

namespace servoarm {

namespace {

Eigen::Isometry3d dh_transform(const DHRow& row, double theta, double ca, double sa) {
    const double ct = std::cos(theta + row.theta_offset);
    const double st = std::sin(theta + row.theta_offset);
    Eigen::Isometry3d t;
    t.matrix() << ct, -st * ca, st * sa, row.a * ct,
                  st, ct * ca, -ct * sa, row.a * st,
                  0.0, sa, ca, row.d,
                  0.0, 0.0, 0.0, 1.0;
    return t;
}

}  // namespace

DHChain::DHChain(const std::array<DHRow, kJoints>& rows, const Eigen::Isometry3d& base,
                 const Eigen::Isometry3d& tool)
    : rows_(rows), base_(base), tool_(tool) {
    for (int i = 0; i < kJoints; ++i) {
        cos_alpha_[i] = std::cos(rows[i].alpha);
        sin_alpha_[i] = std::sin(rows[i].alpha);
    }
}

Eigen::Isometry3d DHChain::link(int i, double theta) const {
    return dh_transform(rows_[i], theta, cos_alpha_[i], sin_alpha_[i]);
}

Eigen::Isometry3d DHChain::tcp(const Vector6d& q) const {
    Eigen::Isometry3d t = base_;
    for (int i = 0; i < kJoints; ++i) t = t * link(i, q[i]);
    return t * tool_;
}

std::array<Eigen::Isometry3d, kJoints + 2> DHChain::frames(const Vector6d& q) const {
    std::array<Eigen::Isometry3d, kJoints + 2> out;
    out[0] = base_;
    for (int i = 0; i < kJoints; ++i) out[i + 1] = out[i] * link(i, q[i]);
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
