// Inverse kinematics of the UR class (three parallel axes 2-4, a wrist that is not spherical),
// and the IK of calibrated robots: the closed form of their nominal class as the seed, Newton
// refinement on the calibrated chain.
//
// Units: metres and radians; joint angles are DH angles (without the rows' theta offsets).
// Kept free of Pinocchio so that it compiles fast.
#pragma once

#include <string>
#include <variant>

#include "servoarm/ik.hpp"

namespace servoarm {

/// Empty if the UR closed form handles this chain; otherwise the reason, naming the DH row.
/// The class: alpha1, alpha4, alpha5 = +-pi/2, alpha2 = alpha3 = alpha6 = 0 (axes 2, 3, 4
/// parallel), a1 = a4 = a5 = a6 = 0, a2 and a3 non-zero; any d, any theta offsets.
std::string ur_ik_incompatibility(const DHChain& chain);

/// Closed-form IK of the UR class, 8 branches in the order of IKSolutions
/// (index = 4*(ARM>0) + 2*(ELBOW>0) + (FLIP>0)), with these flags:
/// ARM (shoulder) -1: theta1 = psi + asin(s1 d/rho), +1: theta1 = psi + pi - asin(s1 d/rho), where
///   psi is the azimuth of the wrist point (origin of DH frame 5) and d = d2 + d3 + d4 the
///   lateral offset; ELBOW +1: sin(theta3 + offset3) > 0, -1: < 0;
///   FLIP (wrist) +1: sin(theta5 + offset5) <= 0, -1: > 0 (as for the OPW robots).
/// A branch that cannot reach the pose is flagged kBranchUnreachable; reach is not kReachable
/// only if no branch reaches it (kInsideShoulderOffset: the wrist point lies inside the
/// lateral-offset cylinder; kBeyondReach/kInsideReach: out of the arm's reach on every branch).
class URIK {
public:
    /// Throws std::invalid_argument if the chain is not of the UR class.
    URIK(const DHChain& chain, const JointLimits& limits, const IKTolerances& tol = {});

    /// All eight branches for the TCP pose `tcp` (world frame); angles turned by 2*pi to the
    /// reference inside the limits, free angles at singularities taken from the reference.
    void solve(const Eigen::Isometry3d& tcp, const Vector6d& reference, IKSolutions& out) const;

    /// IK along a path with configuration continuity (see AnalyticIK::track).
    std::size_t track(const Eigen::Isometry3d* poses, std::size_t n, const Vector6d& start, double max_step,
                      double* q_out, std::uint8_t* branch_out, std::uint8_t* status_out) const;

private:
    DHChain chain_;
    JointLimits limits_;
    IKTolerances tol_;
    Eigen::Isometry3d base_inv_, tool_inv_;
    double lateral_;     // d2 + d3 + d4 [m]
    double s1_, kappa_;  // sign of sin(alpha1); cos(theta5) = kappa * (z6 . z1)
};

/// The closed-form classes of a nominal structure.
enum class IKClass : std::uint8_t { kOPW = 0, kUR = 1 };

/// IK of a chain near a closed-form class, such as a calibrated robot: every branch of the
/// closed form on `nominal` (the chain with the class's structure, same base and tool) is the
/// seed of Newton refinement (damped least squares) on `chain` to `newton.tolerance`. Same
/// flags, limits and 2*pi turns as the closed form; a branch whose refinement does not converge
/// is flagged kBranchUnreachable. The seed clamps poses up to `seed_reach` [m] beyond the
/// nominal workspace onto its boundary, since the calibrated arm may reach them.
class RefinedIK {
public:
    static constexpr double seed_reach = 0.01;

    /// Throws std::invalid_argument if `nominal` is not of class `kind`.
    RefinedIK(const DHChain& chain, const DHChain& nominal, IKClass kind, const JointLimits& limits,
              const IKTolerances& tol = {}, const NumericIKOptions& newton = {});

    void solve(const Eigen::Isometry3d& tcp, const Vector6d& reference, IKSolutions& out) const;

    std::size_t track(const Eigen::Isometry3d* poses, std::size_t n, const Vector6d& start, double max_step,
                      double* q_out, std::uint8_t* branch_out, std::uint8_t* status_out) const;

private:
    DHChain chain_;
    std::variant<AnalyticIK, URIK> seed_;
    JointLimits limits_;
    IKTolerances tol_;
    NumericIKOptions newton_;
};

}  // namespace servoarm
