// Forward kinematics of a serial six-joint chain in standard Denavit-Hartenberg form.
//
// Units: metres and radians. Joint angles are DH angles (without the row's theta offset);
// the mapping to a robot controller's joint angles lives in the Python layer.
#pragma once

#include <Eigen/Geometry>
#include <array>

namespace servoarm {

constexpr int kJoints = 6;

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

/// One standard DH row: A_i = Rz(theta + theta_offset) Tz(d) Tx(a) Rx(alpha).
struct DHRow {
    double a = 0.0;             ///< link length along x_i [m]
    double d = 0.0;             ///< joint offset along z_{i-1} [m]
    double alpha = 0.0;         ///< link twist about x_i [rad]
    double theta_offset = 0.0;  ///< constant added to the joint angle [rad]
};

/// A six-joint DH chain between a base frame and a tool (TCP) frame.
///
/// base: world -> DH frame 0.  tool: DH frame 6 (flange) -> TCP.
class DHChain {
public:
    DHChain(const std::array<DHRow, kJoints>& rows, const Eigen::Isometry3d& base, const Eigen::Isometry3d& tool);

    const std::array<DHRow, kJoints>& rows() const { return rows_; }
    const Eigen::Isometry3d& base() const { return base_; }
    const Eigen::Isometry3d& tool() const { return tool_; }

    /// TCP pose in the world frame for joint angles q [rad].
    Eigen::Isometry3d tcp(const Vector6d& q) const;

    /// World poses of DH frames 0..6 followed by the TCP (8 frames).
    std::array<Eigen::Isometry3d, kJoints + 2> frames(const Vector6d& q) const;

    /// Geometric Jacobian at the TCP in the world frame: rows 0-2 map joint rates [rad/s]
    /// to the linear TCP velocity [m/s], rows 3-5 to the angular velocity [rad/s].
    Matrix6d jacobian(const Vector6d& q) const;

    /// The transform of DH row i (0-based) at joint angle theta [rad].
    Eigen::Isometry3d link(int i, double theta) const;

private:
    /// sin and cos of every row's DH angle q_i + theta_offset_i.
    struct Turns {
        std::array<double, kJoints> sin, cos;
    };
    Turns turns(const Vector6d& q) const;

    std::array<DHRow, kJoints> rows_;
    std::array<double, kJoints> cos_alpha_, sin_alpha_;
    Eigen::Isometry3d base_;
    Eigen::Isometry3d tool_;
};

}  // namespace servoarm
