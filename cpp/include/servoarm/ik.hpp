// Inverse kinematics: analytic for ortho-parallel arms with a spherical wrist (the paper's class),
// damped least squares for any other DH chain.
//
// Units: metres and radians; joint angles are DH angles (without the rows' theta offsets).
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "servoarm/kinematics.hpp"

namespace servoarm {

/// Position limits per joint [rad].
struct JointLimits {
    Vector6d lower = Vector6d::Constant(-1e9);
    Vector6d upper = Vector6d::Constant(1e9);
};

/// Bit flags of one IK solution.
enum IKStatus : std::uint8_t {
    kIKOk = 0,
    kWristSingular = 1,       ///< sin(theta5) ~ 0: only theta4 + theta6 (or -) is determined
    kShoulderSingular = 2,    ///< wrist centre on axis 1 (or on the shoulder-offset cylinder)
    kElbowSingular = 4,       ///< elbow stretched or folded: both ELBOW branches coincide
    kOutOfLimits = 8,         ///< no 2*pi turn of some joint lies inside its limits
    kBranchUnreachable = 16,  ///< this ARM branch cannot reach the wrist centre (the other can)
};

/// Why a pose has no analytic solution at all.
enum class Reach : std::uint8_t {
    kReachable = 0,
    kBeyondReach = 1,           ///< wrist centre farther from the shoulder than the arm reaches
    kInsideReach = 2,           ///< wrist centre closer to the shoulder than the folded arm
    kInsideShoulderOffset = 3,  ///< wrist centre closer to axis 1 than the lateral offset
};

/// One solution with the paper's configuration flags (each -1 or +1):
/// ARM  -1: wrist centre in front of axis 1 (on the side of the shoulder offset a1), +1 behind;
/// ELBOW -1: elbow above the line from shoulder to wrist centre (precisely: to its left, seen
///   from the side with the wrist centre's side of axis 1 to the right), +1 below it;
/// FLIP +1: sin(theta5 + offset5) <= 0, -1: > 0. (So the paper's zero pose and its P1-P2
/// path share one configuration, ARM = ELBOW = -1, FLIP = +1, with DH theta5 = -20 deg on the path.)
struct IKSolution {
    Vector6d q = Vector6d::Zero();
    int arm = 0;
    int elbow = 0;
    int flip = 0;
    std::uint8_t status = kIKOk;
};

/// All eight branches of one pose, in the fixed order index = 4*(ARM>0) + 2*(ELBOW>0) + (FLIP>0).
/// Branches are either all present or, when reach != kReachable, all absent.
struct IKSolutions {
    std::array<IKSolution, 8> branch;
    Reach reach = Reach::kReachable;
};

/// Tolerances of the analytic solver.
struct IKTolerances {
    /// |sin(theta5 + offset5)|, |sin| of the elbow angle, and the forward distance [m] of the
    /// wrist centre from axis 1 (sqrt(rho^2 - lateral offset^2)) below which a solution is
    /// flagged singular: joint errors are amplified by more than 1/singular there.
    double singular = 1e-6;
    double reach = 1e-10;  ///< [m] reach overshoot still clamped onto the workspace boundary
    double limits = 1e-9;  ///< [rad] slack on joint limits
};

/// The turn theta + 2*pi*k nearest to `reference` among those inside [lower - slack, upper +
/// slack] of joint j; `inside` is false (and the nearest turn returned) if no turn lies inside.
double nearest_turn_inside(const JointLimits& limits, double slack, int j, double theta, double reference,
                           bool& inside);

/// IK along a path of n poses with configuration continuity, for any solver with
/// solve(tcp, reference, IKSolutions&): each pose takes the usable branch nearest to the previous
/// solution (the first to `start`). Writes q (n, 6), the branch index and status of each pose;
/// returns how many poses were solved (< n where no branch is usable, or where the nearest one
/// jumps by more than max_step [rad] in a joint).
template <class Solver>
std::size_t track_path(const Solver& solver, const Eigen::Isometry3d* poses, std::size_t n, const Vector6d& start,
                       double max_step, double* q_out, std::uint8_t* branch_out, std::uint8_t* status_out) {
    Vector6d previous = start;
    IKSolutions sols;
    for (std::size_t k = 0; k < n; ++k) {
        solver.solve(poses[k], previous, sols);
        if (sols.reach != Reach::kReachable) return k;
        int best = -1;
        double best_dist = 0.0;
        for (int b = 0; b < 8; ++b) {
            if (sols.branch[b].status & (kOutOfLimits | kBranchUnreachable)) continue;
            const double dist = (sols.branch[b].q - previous).squaredNorm();
            if (best < 0 || dist < best_dist) {
                best = b;
                best_dist = dist;
            }
        }
        if (best < 0) return k;
        const IKSolution& sol = sols.branch[best];
        if ((sol.q - previous).cwiseAbs().maxCoeff() > max_step) return k;
        Eigen::Map<Vector6d>(q_out + kJoints * k) = sol.q;
        branch_out[k] = static_cast<std::uint8_t>(best);
        status_out[k] = sol.status;
        previous = sol.q;
    }
    return n;
}

/// Empty if the analytic solver handles this chain; otherwise the reason, naming the DH row.
std::string analytic_ik_incompatibility(const DHChain& chain);

/// Closed-form IK (wrist centre, ARM/ELBOW geometry for joints 1-3, wrist angles 4-6).
class AnalyticIK {
public:
    /// Throws std::invalid_argument if the chain is not of the analytic class.
    AnalyticIK(const DHChain& chain, const JointLimits& limits, const IKTolerances& tol = {});

    /// All eight branches for the TCP pose `tcp` (world frame). Each angle is the turn by a
    /// multiple of 2*pi nearest to `reference` that lies inside the limits; at singularities
    /// the free angle is taken from `reference`, so the result is continuous and never NaN.
    void solve(const Eigen::Isometry3d& tcp, const Vector6d& reference, IKSolutions& out) const;

    /// IK along a path of n poses with configuration continuity: each pose takes the usable
    /// branch nearest to the previous solution (the first to `start`). Writes q (n, 6), the
    /// branch index and status of each pose; returns how many poses were solved (< n where
    /// no branch is usable, or where the nearest one jumps by more than max_step [rad] in a joint).
    std::size_t track(const Eigen::Isometry3d* poses, std::size_t n, const Vector6d& start, double max_step,
                      double* q_out, std::uint8_t* branch_out, std::uint8_t* status_out) const;

private:
    DHChain chain_;
    JointLimits limits_;
    IKTolerances tol_;
    Eigen::Isometry3d base_inv_, tool_inv_;
    bool base_is_identity_ = false;
    int s1_, s3_, s4_, s5_;                       // signs of sin(alpha_i)
    double lateral_;                              // wrist centre offset along z1 [m]
    double upper_arm_, forearm_, forearm_angle_;  // planar two-link arm [m, m, rad]
    double cos_forearm_, sin_forearm_;
    double front_sign_;                // +1 if a1 >= 0: "front" is along +x1
    Eigen::Vector3d wrist_axis_in_6_;  // z5 in frame 6
    // cos and sin of alpha1, alpha3, alpha4, alpha5: the turns Rx(alpha_i) are applied to
    // vectors as 2x2 rotations (a 3x3 product would multiply by the zeros too)
    double c1_, sn1_, c3_, sn3_, c4_, sn4_, c5_, sn5_;
    Vector6d lower_, upper_;  // the limits widened by tol_.limits [rad]

    double to_limits(int joint, double theta, double reference, bool& inside) const;
};

/// Options and result of the numerical solver.
struct NumericIKOptions {
    int max_iterations = 200;
    double tolerance = 1e-12;  ///< on |position error| [m] and |rotation error| [rad]
    double damping = 1e-3;     ///< initial Levenberg-Marquardt damping
};

struct NumericIKResult {
    Vector6d q = Vector6d::Zero();
    bool converged = false;
    int iterations = 0;
    double position_error = 0.0;  ///< [m]
    double rotation_error = 0.0;  ///< [rad]
};

/// Damped least squares (Levenberg-Marquardt) from the start vector q0, for any DH chain.
/// Joints are clamped to their limits in every step.
NumericIKResult solve_numeric(const DHChain& chain, const JointLimits& limits, const Eigen::Isometry3d& tcp,
                              const Vector6d& q0, const NumericIKOptions& options = {});

}  // namespace servoarm
