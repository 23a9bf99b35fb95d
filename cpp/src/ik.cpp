#include "servoarm/ik.hpp"

#include "atan2_pair.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace servoarm {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;
constexpr double kGeometryTol = 1e-12;  // exactness demanded of the DH rows that define the class
// Below this |sin theta5| (or distance [m] of the wrist centre from axis 1) the free angle is
// taken from the reference. It must be tiny: the choice costs a pose error of up to this much.
constexpr double kDegenerate = 1e-10;

bool is_zero(double v) { return std::abs(v) <= kGeometryTol; }
// |cos| is linear in the error of alpha near +-pi/2 (1 - |sin| would let 1e-6 rad through).
bool is_quarter_turn(double alpha) { return std::abs(std::cos(alpha)) <= kGeometryTol; }
int sign_of_sin(double alpha) { return std::sin(alpha) > 0.0 ? 1 : -1; }

// std::floor, std::ceil and std::nearbyint are library calls on the x86-64 baseline the module
// is built for (SSE4.1's roundsd is not in it, see CMakeLists.txt); these give the same values
// inline. Doubles of magnitude 2^52 and above (and inf, NaN) are integers already.
constexpr double kTwoTo52 = 4503599627370496.0;
inline double floor_of(double x) {
    if (!(std::abs(x) < kTwoTo52)) return x;
    const double t = static_cast<double>(static_cast<long long>(x));  // truncated towards zero
    return t > x ? t - 1.0 : t;
}
inline double ceil_of(double x) {
    if (!(std::abs(x) < kTwoTo52)) return x;
    const double t = static_cast<double>(static_cast<long long>(x));
    return t < x ? t + 1.0 : t;
}
inline double nearest_integer(double x) {  // ties to even, as std::nearbyint in the default mode
    if (!(std::abs(x) < kTwoTo52)) return x;
    return std::copysign((std::abs(x) + kTwoTo52) - kTwoTo52, x);
}

std::string describe(int row, const char* field, double value, const char* needed) {
    std::ostringstream s;
    s << "DH row " << row << ": " << field << " = " << value << ", the analytic solver needs " << needed;
    return s.str();
}

}  // namespace

std::string analytic_ik_incompatibility(const DHChain& chain) {
    const auto& r = chain.rows();
    if (!is_quarter_turn(r[0].alpha))
        return describe(1, "alpha", r[0].alpha, "+-pi/2 (axis 2 perpendicular to axis 1)");
    if (!is_zero(std::sin(r[1].alpha)) || std::cos(r[1].alpha) < 0.0)
        return describe(2, "alpha", r[1].alpha, "0 (axes 2 and 3 parallel)");
    if (!is_quarter_turn(r[2].alpha))
        return describe(3, "alpha", r[2].alpha, "+-pi/2 (axis 4 perpendicular to axis 3)");
    if (!is_quarter_turn(r[3].alpha)) return describe(4, "alpha", r[3].alpha, "+-pi/2 (spherical wrist)");
    if (!is_quarter_turn(r[4].alpha)) return describe(5, "alpha", r[4].alpha, "+-pi/2 (spherical wrist)");
    if (!is_zero(r[3].a)) return describe(4, "a", r[3].a, "0 (spherical wrist)");
    if (!is_zero(r[4].a)) return describe(5, "a", r[4].a, "0 (spherical wrist)");
    if (!is_zero(r[4].d)) return describe(5, "d", r[4].d, "0 (spherical wrist)");
    if (!is_zero(r[5].a)) return describe(6, "a", r[5].a, "0 (flange on axis 6)");
    if (r[1].a <= kGeometryTol) return describe(2, "a", r[1].a, "a positive upper-arm length");
    if (std::hypot(r[2].a, r[3].d) <= kGeometryTol)
        return describe(4, "d", r[3].d, "a forearm of non-zero length (a3, d4 not both 0)");
    return {};
}

AnalyticIK::AnalyticIK(const DHChain& chain, const JointLimits& limits, const IKTolerances& tol)
    : chain_(chain), limits_(limits), tol_(tol) {
    const std::string why = analytic_ik_incompatibility(chain);
    if (!why.empty()) throw std::invalid_argument(why);
    const auto& r = chain.rows();
    base_inv_ = chain.base().inverse();
    base_is_identity_ = chain.base().matrix().isIdentity(0.0);
    tool_inv_ = chain.tool().inverse();
    s1_ = sign_of_sin(r[0].alpha);
    s3_ = sign_of_sin(r[2].alpha);
    s4_ = sign_of_sin(r[3].alpha);
    s5_ = sign_of_sin(r[4].alpha);
    lateral_ = r[1].d + r[2].d;
    upper_arm_ = r[1].a;
    // Elbow to wrist centre, in frame 2 before the turn of joint 3: (a3, -sin(alpha3) d4).
    forearm_ = std::hypot(r[2].a, r[3].d);
    forearm_angle_ = std::atan2(-s3_ * r[3].d, r[2].a);
    cos_forearm_ = std::cos(forearm_angle_);
    sin_forearm_ = std::sin(forearm_angle_);
    front_sign_ = r[0].a >= 0.0 ? 1.0 : -1.0;
    wrist_axis_in_6_ = Eigen::Vector3d(0.0, std::sin(r[5].alpha), std::cos(r[5].alpha));
    c1_ = std::cos(r[0].alpha);
    sn1_ = std::sin(r[0].alpha);
    c3_ = std::cos(r[2].alpha);
    sn3_ = std::sin(r[2].alpha);
    c4_ = std::cos(r[3].alpha);
    sn4_ = std::sin(r[3].alpha);
    c5_ = std::cos(r[4].alpha);
    sn5_ = std::sin(r[4].alpha);
    lower_ = limits.lower.array() - tol.limits;
    upper_ = limits.upper.array() + tol.limits;
}

namespace {

// The turn theta + 2*pi*k nearest to the reference inside [lo, hi] [rad]: the distance is convex
// in k, so the best k is the unconstrained one clamped into the range.
inline double turn_inside(double lo, double hi, double theta, double reference, bool& inside) {
    // The common case; one test of all three conditions (& rather than &&: one branch to predict).
    if ((std::abs(reference - theta) <= kPi) & (theta >= lo) & (theta <= hi)) {
        inside = true;
        return theta;
    }
    const double k_nearest = nearest_integer((reference - theta) * (1.0 / kTwoPi));
    const double k_lo = ceil_of((lo - theta) * (1.0 / kTwoPi));
    const double k_hi = floor_of((hi - theta) * (1.0 / kTwoPi));
    inside = k_lo <= k_hi;
    const double k = inside ? std::clamp(k_nearest, k_lo, k_hi) : k_nearest;
    return theta + kTwoPi * k;
}

}  // namespace

double nearest_turn_inside(const JointLimits& limits, double slack, int j, double theta, double reference,
                           bool& inside) {
    return turn_inside(limits.lower[j] - slack, limits.upper[j] + slack, theta, reference, inside);
}

inline double AnalyticIK::to_limits(int j, double theta, double reference, bool& inside) const {
    return turn_inside(lower_[j], upper_[j], theta, reference, inside);  // the widened limits
}

void AnalyticIK::solve(const Eigen::Isometry3d& tcp, const Vector6d& reference, IKSolutions& out) const {
    const auto& r = chain_.rows();
    // DH frame 6 in DH frame 0 (most robots stand at the world origin: no product with the base).
    const Eigen::Isometry3d flange = base_is_identity_ ? tcp * tool_inv_ : base_inv_ * tcp * tool_inv_;
    const Eigen::Matrix3d& r06 = flange.linear();
    const Eigen::Vector3d wc_axis = r06 * wrist_axis_in_6_;  // z5 in frame 0
    const Eigen::Vector3d wc = flange.translation() - r[5].d * wc_axis;

    // Joint 1: in the frame turned by phi1, the wrist centre lies at (x', y') with y' fixed by
    // the lateral offset; x' = +-sqrt(rho^2 - y'^2) gives the front and back (ARM) solutions.
    const double y1 = -s1_ * lateral_;
    const double rho2 = wc.x() * wc.x() + wc.y() * wc.y();
    double x1_sq = rho2 - y1 * y1;
    if (x1_sq < -2.0 * std::abs(y1) * tol_.reach) {
        out.reach = Reach::kInsideShoulderOffset;
        return;
    }
    x1_sq = std::max(x1_sq, 0.0);
    const double x1_abs = std::sqrt(x1_sq);
    const bool shoulder_singular = x1_abs < tol_.singular;

    // The angles are computed for the two ARM branches (index a), then for their two ELBOW
    // branches (index e), in pairs: atan2_pair takes both lanes of a pair at once.
    // Planar two-link problem in frame 1 for both ARM branches: the wrist centre relative to
    // joint 2 at (u, v), links of lengths a2 and L with the forearm turned by forearm_angle_.
    const double v = s1_ * (wc.z() - r[0].d);
    Pair cos1, sin1, u, cos_gamma;
    for (int a = 0; a < 2; ++a) {
        const int arm = a == 0 ? -1 : 1;
        const double x1 = -arm * front_sign_ * x1_abs;
        // Rz(phi1) (x1, y1) points at the wrist centre; |(x1, y1)| = rho up to the clamping above
        const double inv_norm = 1.0 / std::sqrt(rho2 * (x1 * x1 + y1 * y1));
        cos1[a] = (wc.x() * x1 + wc.y() * y1) * inv_norm;
        sin1[a] = (wc.y() * x1 - wc.x() * y1) * inv_norm;
        u[a] = x1 - r[0].a;
        cos_gamma[a] =
            (u[a] * u[a] + v * v - upper_arm_ * upper_arm_ - forearm_ * forearm_) / (2.0 * upper_arm_ * forearm_);
    }
    Pair phi1 = atan2_pair(sin1, cos1);
    if (rho2 < kDegenerate * kDegenerate) {  // on axis 1: keep the reference turn
        const double phi1_ref = reference[0] + r[0].theta_offset;
        phi1 = Pair{phi1_ref, phi1_ref + kPi};
        for (int a = 0; a < 2; ++a) {
            cos1[a] = std::cos(phi1[a]);
            sin1[a] = std::sin(phi1[a]);
        }
    }
    // The pose is unreachable only if neither ARM branch reaches the wrist centre; the reason
    // given is the front branch's.
    const double reach_slack = tol_.reach / std::min(upper_arm_, forearm_);
    if (std::abs(cos_gamma[0]) > 1.0 + reach_slack && std::abs(cos_gamma[1]) > 1.0 + reach_slack) {
        out.reach = cos_gamma[0] > 0.0 ? Reach::kBeyondReach : Reach::kInsideReach;
        return;
    }
    out.reach = Reach::kReachable;

    Pair cg, sg_abs;
    for (int a = 0; a < 2; ++a) {
        cg[a] = std::clamp(cos_gamma[a], -1.0, 1.0);
        sg_abs[a] = std::sqrt(std::max(0.0, 1.0 - cg[a] * cg[a]));
    }
    const Pair phi2_wc = atan2_pair(Pair{v, v}, u);  // direction of the wrist centre from joint 2
    // The two ELBOW branches mirror the triangle: gamma and the shoulder angle beta change sign.
    const Pair gamma_abs = atan2_pair(sg_abs, cg);
    const Pair beta_abs = atan2_pair(forearm_ * sg_abs, upper_arm_ + forearm_ * cg);

    // The wrist needs columns 0 and 2 of M = R03^T R06 Rx(-alpha6) = Rz(phi4) Rx4 Rz(phi5) Rx5 Rz(phi6);
    // column 2 of R06 Rx(-alpha6) is the wrist axis (above), column 0 that of R06.
    const Eigen::Vector3d w0 = r06.col(0);
    const Eigen::Vector3d& w2 = wc_axis;
    const double phi4_ref = reference[3] + r[3].theta_offset;
    const int ref_flip = std::sin(reference[4] + r[4].theta_offset) <= 0.0 ? 1 : -1;
    for (int a = 0; a < 2; ++a) {
        const int arm = a == 0 ? -1 : 1;
        const bool branch_reaches = std::abs(cos_gamma[a]) <= 1.0 + reach_slack;
        const bool elbow_singular = sg_abs[a] < tol_.singular;
        // Joint angles and their "inside the limits" per ARM (joint 1) and per ARM and ELBOW
        // (joints 2, 3): shared by the branches below them.
        bool inside1 = false;
        const double q1 = to_limits(0, phi1[a] - r[0].theta_offset, reference[0], inside1);
        // B = Rx1^T Rz(-phi1) [w0 w2]: the world columns seen in frame 1.
        auto to_frame1 = [&](const Eigen::Vector3d& w) {
            const double x = cos1[a] * w.x() + sin1[a] * w.y(), y = -sin1[a] * w.x() + cos1[a] * w.y();
            return Eigen::Vector3d(x, c1_ * y + sn1_ * w.z(), -sn1_ * y + c1_ * w.z());
        };
        const Eigen::Vector3d b0 = to_frame1(w0), b2 = to_frame1(w2);
        Pair phi2, phi3, c4_first, s4_first, sin5_first, cos5, x6x, x6y;
        std::uint8_t status[2];
        bool wrist_degenerate[2];
        for (int e = 0; e < 2; ++e) {
            const int elbow = e == 0 ? -1 : 1;
            // ELBOW = ARM * sign((u x w) . (z0 x front)), and (u x w).(z0 x x1) = -s1 a2 L sin(gamma).
            const double side = -s1_ * front_sign_ * arm * elbow;
            phi2[e] = phi2_wc[a] - side * beta_abs[a];
            phi3[e] = side * gamma_abs[a] - forearm_angle_;
            // alpha2 = 0, so R03 = Rz(phi1) Rx1 Rz(phi2 + phi3) Rx3, where
            // phi2 + phi3 = phi2_wc + side * (gamma - beta) - forearm_angle and, from the triangle,
            // cos(gamma - beta) = (a2 cos(gamma) + L) / dist, sin(gamma - beta) = a2 sin(gamma) / dist,
            // dist = |(u, v)|. The sum of the two angles is normalised below, so the common
            // factor 1/dist of both is left out.
            double c23, s23;
            if (u[a] * u[a] + v * v <=
                kDegenerate * kDegenerate) {  // wrist centre on joint 2 (only reachable if a2 = L)
                c23 = std::cos(phi2[e] + phi3[e]);
                s23 = std::sin(phi2[e] + phi3[e]);
            } else {
                const double cd = upper_arm_ * cg[a] + forearm_, sd = side * upper_arm_ * sg_abs[a];
                const double c = u[a] * cd - v * sd, s = v * cd + u[a] * sd;
                const double inv_n = 1.0 / std::sqrt(c * c + s * s);
                c23 = (c * cos_forearm_ + s * sin_forearm_) * inv_n;
                s23 = (s * cos_forearm_ - c * sin_forearm_) * inv_n;
            }
            // Columns 0 and 2 of M = Rx3^T Rz(-(phi2 + phi3)) B.
            auto to_frame3 = [&](const Eigen::Vector3d& b) {
                const double x = c23 * b.x() + s23 * b.y(), y = -s23 * b.x() + c23 * b.y();
                return Eigen::Vector3d(x, c3_ * y + sn3_ * b.z(), -sn3_ * y + c3_ * b.z());
            };
            const Eigen::Vector3d mx = to_frame3(b0), z = to_frame3(b2);
            const double zxy = std::sqrt(z.x() * z.x() + z.y() * z.y());
            wrist_degenerate[e] = zxy < kDegenerate;

            // FLIP -1 first; FLIP +1 turns phi4 by pi, which negates sin(phi4), cos(phi4), phi5.
            // Rz(-phi4) z = (s5 sin(phi5), 0, -s4 s5 cos(phi5)) with sign(sin phi5) = -FLIP.
            if (wrist_degenerate[e]) {  // only phi4 +- phi6 is fixed: keep phi4 of the reference
                const double phi4 = phi4_ref + (ref_flip == -1 ? 0.0 : kPi);
                c4_first[e] = std::cos(phi4);
                s4_first[e] = std::sin(phi4);
            } else {
                const double scale = s5_ / zxy;
                c4_first[e] = scale * z.x();
                s4_first[e] = scale * z.y();
            }
            sin5_first[e] = s5_ * (c4_first[e] * z.x() + s4_first[e] * z.y());
            cos5[e] = -s4_ * s5_ * z.z();
            // Rz(phi6) e_x = Rx5^T Rz(-phi5) Rx4^T Rz(-phi4) M e_x; (sin5, cos5) are unit to rounding.
            const double x4x = c4_first[e] * mx.x() + s4_first[e] * mx.y();
            const double x4y = -s4_first[e] * mx.x() + c4_first[e] * mx.y();
            const double x5x = x4x, x5y = c4_ * x4y + sn4_ * mx.z(), x5z = -sn4_ * x4y + c4_ * mx.z();
            x6x[e] = cos5[e] * x5x + sin5_first[e] * x5y;
            x6y[e] = c5_ * (-sin5_first[e] * x5x + cos5[e] * x5y) + sn5_ * x5z;

            status[e] = kIKOk;
            if (zxy < tol_.singular) status[e] |= kWristSingular;
            if (shoulder_singular) status[e] |= kShoulderSingular;
            if (elbow_singular) status[e] |= kElbowSingular;
            if (!branch_reaches) status[e] |= kBranchUnreachable;
        }
        Pair phi4_first = atan2_pair(s4_first, c4_first);  // = atan2(s5 z_y, s5 z_x) unless degenerate
        const Pair phi5_first = atan2_pair(sin5_first, cos5);
        const Pair phi6_first = atan2_pair(x6y, x6x);
        for (int e = 0; e < 2; ++e) {
            if (wrist_degenerate[e]) phi4_first[e] = phi4_ref + (ref_flip == -1 ? 0.0 : kPi);
            bool inside2 = false, inside3 = false;
            const double q2 = to_limits(1, phi2[e] - r[1].theta_offset, reference[1], inside2);
            const double q3 = to_limits(2, phi3[e] - r[2].theta_offset, reference[2], inside3);
            const bool inside123 = inside1 && inside2 && inside3;
            for (int f = 0; f < 2; ++f) {
                // With alpha4, alpha5 = +-pi/2: Rz(phi4 + pi) Rx4 Rz(-phi5) Rx5 Rz(phi6 - pi) = the same M.
                const double phi4 = f == 0 ? phi4_first[e] : phi4_first[e] + kPi;
                const double phi5 = f == 0 ? phi5_first[e] : -phi5_first[e];
                const double phi6 = f == 0 ? phi6_first[e] : phi6_first[e] - kPi;
                IKSolution& sol = out.branch[4 * a + 2 * e + f];
                sol.arm = arm;
                sol.elbow = e == 0 ? -1 : 1;
                sol.flip = f == 0 ? -1 : 1;
                bool inside4 = false, inside5 = false, inside6 = false;
                sol.q[0] = q1;
                sol.q[1] = q2;
                sol.q[2] = q3;
                sol.q[3] = to_limits(3, phi4 - r[3].theta_offset, reference[3], inside4);
                sol.q[4] = to_limits(4, phi5 - r[4].theta_offset, reference[4], inside5);
                sol.q[5] = to_limits(5, phi6 - r[5].theta_offset, reference[5], inside6);
                sol.status = status[e];
                if (!(inside123 && inside4 && inside5 && inside6)) sol.status |= kOutOfLimits;
            }
        }
    }
}

std::size_t AnalyticIK::track(const Eigen::Isometry3d* poses, std::size_t n, const Vector6d& start, double max_step,
                              double* q_out, std::uint8_t* branch_out, std::uint8_t* status_out) const {
    return track_path(*this, poses, n, start, max_step, q_out, branch_out, status_out);
}

NumericIKResult solve_numeric(const DHChain& chain, const JointLimits& limits, const Eigen::Isometry3d& tcp,
                              const Vector6d& q0, const NumericIKOptions& options) {
    NumericIKResult res;
    res.q = q0.cwiseMax(limits.lower).cwiseMin(limits.upper);
    double lambda = options.damping;

    auto error_of = [&](const Vector6d& q) {
        const Eigen::Isometry3d t = chain.tcp(q);
        Vector6d err;
        err.head<3>() = tcp.translation() - t.translation();
        const Eigen::AngleAxisd aa(tcp.linear() * t.linear().transpose());  // world-frame rotation error
        err.tail<3>() = aa.angle() * aa.axis();
        return err;
    };

    Vector6d err = error_of(res.q);
    for (res.iterations = 0; res.iterations < options.max_iterations; ++res.iterations) {
        res.position_error = err.head<3>().norm();
        res.rotation_error = err.tail<3>().norm();
        if (res.position_error <= options.tolerance && res.rotation_error <= options.tolerance) {
            res.converged = true;
            break;
        }
        const Matrix6d j = chain.jacobian(res.q);
        const Matrix6d jjt = j * j.transpose() + lambda * lambda * Matrix6d::Identity();
        const Vector6d step = j.transpose() * jjt.ldlt().solve(err);
        const Vector6d q_new = (res.q + step).cwiseMax(limits.lower).cwiseMin(limits.upper);
        const Vector6d err_new = error_of(q_new);
        if (err_new.squaredNorm() < err.squaredNorm()) {
            res.q = q_new;
            err = err_new;
            lambda = std::max(lambda * 0.3, 1e-9);
        } else {
            lambda = std::min(lambda * 10.0, 1e3);
        }
    }
    res.position_error = err.head<3>().norm();
    res.rotation_error = err.tail<3>().norm();
    return res;
}

}  // namespace servoarm
