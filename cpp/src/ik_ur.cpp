#include "servoarm/ik_ur.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace servoarm {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kGeometryTol = 1e-12;  // exactness demanded of the DH rows that define the class
constexpr double kDegenerate = 1e-10;   // below it a free angle is taken from the reference
constexpr int kFixedPointSteps = 20;    // of RefinedIK's closed-form iteration (it needs about 5)

bool is_zero(double v) { return std::abs(v) <= kGeometryTol; }
bool is_quarter_turn(double alpha) { return std::abs(std::cos(alpha)) <= kGeometryTol; }
bool is_no_turn(double alpha) { return is_zero(std::sin(alpha)) && std::cos(alpha) > 0.0; }
double sign_of_sin(double alpha) { return std::sin(alpha) > 0.0 ? 1.0 : -1.0; }

std::string describe(int row, const char* field, double value, const char* needed) {
    std::ostringstream s;
    s << "DH row " << row << ": " << field << " = " << value << ", the UR closed form needs " << needed;
    return s.str();
}

Eigen::Matrix3d rot_z(double t) { return Eigen::AngleAxisd(t, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }
Eigen::Matrix3d rot_x(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }

// Sine or cosine value from a computation that may overshoot +-1 by rounding (or by less than
// `slack` on the workspace boundary): clamped; false if it overshoots by more.
bool clamp_unit(double& v, double slack) {
    if (std::abs(v) > 1.0 + slack) return false;
    v = std::clamp(v, -1.0, 1.0);
    return true;
}

}  // namespace

std::string ur_ik_incompatibility(const DHChain& chain) {
    const auto& r = chain.rows();
    if (!is_quarter_turn(r[0].alpha))
        return describe(1, "alpha", r[0].alpha, "+-pi/2 (axis 2 perpendicular to axis 1)");
    if (!is_no_turn(r[1].alpha)) return describe(2, "alpha", r[1].alpha, "0 (axes 2 and 3 parallel)");
    if (!is_no_turn(r[2].alpha)) return describe(3, "alpha", r[2].alpha, "0 (axes 3 and 4 parallel)");
    if (!is_quarter_turn(r[3].alpha))
        return describe(4, "alpha", r[3].alpha, "+-pi/2 (axis 5 perpendicular to axis 4)");
    if (!is_quarter_turn(r[4].alpha))
        return describe(5, "alpha", r[4].alpha, "+-pi/2 (axis 6 perpendicular to axis 5)");
    if (!is_no_turn(r[5].alpha)) return describe(6, "alpha", r[5].alpha, "0 (flange normal along axis 6)");
    if (!is_zero(r[0].a)) return describe(1, "a", r[0].a, "0 (axis 2 meets axis 1)");
    for (int i : {3, 4, 5})
        if (!is_zero(r[i].a)) return describe(i + 1, "a", r[i].a, "0 (wrist offsets along the axes only)");
    if (is_zero(r[1].a)) return describe(2, "a", r[1].a, "a non-zero upper-arm length");
    if (is_zero(r[2].a)) return describe(3, "a", r[2].a, "a non-zero forearm length");
    return {};
}

URIK::URIK(const DHChain& chain, const JointLimits& limits, const IKTolerances& tol)
    : chain_(chain), limits_(limits), tol_(tol) {
    const std::string why = ur_ik_incompatibility(chain);
    if (!why.empty()) throw std::invalid_argument(why);
    const auto& r = chain.rows();
    base_inv_ = chain.base().inverse();
    tool_inv_ = chain.tool().inverse();
    lateral_ = r[1].d + r[2].d + r[3].d;
    s1_ = sign_of_sin(r[0].alpha);
    // z6 = z5 = -s5 (-sin th5 x4 + cos th5 y4) and y4 = s4 z1, so z6 . z1 = -s4 s5 cos th5.
    kappa_ = -sign_of_sin(r[3].alpha) * sign_of_sin(r[4].alpha);
}

void URIK::solve(const Eigen::Isometry3d& tcp, const Vector6d& reference, IKSolutions& out) const {
    const auto& r = chain_.rows();
    const Eigen::Isometry3d t06 = base_inv_ * tcp * tool_inv_;
    const Eigen::Vector3d z6 = t06.linear().col(2);
    const Eigen::Vector3d p5 = t06.translation() - r[5].d * z6;  // origin of DH frame 5 (alpha6 = a6 = 0)
    out.reach = Reach::kReachable;
    for (auto& b : out.branch) b = IKSolution{};

    // theta1: axis 2 lies at the lateral offset from the wrist point, s1 (p5 x sin - p5 y cos) = d.
    const double rho = std::hypot(p5.x(), p5.y());
    double u = rho > kDegenerate ? s1_ * lateral_ / rho : (std::abs(lateral_) > kDegenerate ? 2.0 : 0.0);
    // tol_.reach [m] as a slack on the sine: d(u)/d(rho) = -u/rho.
    if (!clamp_unit(u, rho > kDegenerate ? tol_.reach * std::abs(u) / rho : 0.0)) {
        out.reach = Reach::kInsideShoulderOffset;
        return;
    }
    const double psi = rho > kDegenerate ? std::atan2(p5.y(), p5.x()) : reference[0] + r[0].theta_offset;
    const double shoulder_cos = std::sqrt(std::max(0.0, 1.0 - u * u));
    // Forward distance of the wrist point from axis 1, as for the OPW robots.
    const bool shoulder_singular = rho * shoulder_cos <= tol_.singular;
    const double a2 = r[1].a, a3 = r[2].a;
    bool any_reachable = false;
    double beyond = 0.0;  // did the unreachable branches lie beyond (+) or inside (-) the reach?

    for (int arm : {-1, 1}) {
        const double th1 = arm < 0 ? psi + std::asin(u) : psi + kPi - std::asin(u);
        const Eigen::Isometry3d a1 = chain_.link(0, th1 - r[0].theta_offset);
        const Eigen::Vector3d z1 = a1.linear().col(2);
        double c5 = kappa_ * z6.dot(z1);
        clamp_unit(c5, 1.0);  // |z6 . z1| <= 1 up to rounding
        const Eigen::Isometry3d t16 = a1.inverse() * t06;
        for (int flip : {-1, 1}) {
            const double th5 = flip > 0 ? -std::acos(c5) : std::acos(c5);
            // R16 = Rz(th2 + th3 + th4) M Rz(th6), M = Rx(alpha4) Rz(th5) Rx(alpha5): the third row
            // of R16 is the third row of M turned by th6.
            const Eigen::Matrix3d m = rot_x(r[3].alpha) * rot_z(th5) * rot_x(r[4].alpha);
            const double m1 = m(2, 0), m2 = m(2, 1);
            const double r1 = t16.linear()(2, 0), r2 = t16.linear()(2, 1);
            const bool wrist_singular = std::abs(std::sin(th5)) <= tol_.singular;
            const double th6 = m1 * m1 + m2 * m2 > kDegenerate * kDegenerate
                                   ? std::atan2(r1 * m2 - r2 * m1, r1 * m1 + r2 * m2)
                                   : reference[5] + r[5].theta_offset;
            const Eigen::Matrix3d rz234 = t16.linear() * rot_z(th6).transpose() * m.transpose();
            const double th234 = std::atan2(rz234(1, 0), rz234(0, 0));
            const Eigen::Isometry3d t56 =
                chain_.link(4, th5 - r[4].theta_offset) * chain_.link(5, th6 - r[5].theta_offset);
            const Eigen::Vector3d p14 = (t16 * t56.inverse()).translation();
            const double x = p14.x(), y = p14.y();
            const double dist2 = x * x + y * y;
            double c3 = (dist2 - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
            // tol_.reach [m] as a slack on the cosine: d(c3)/d(dist) = dist / (a2 a3).
            const bool reachable = clamp_unit(c3, tol_.reach * std::sqrt(dist2) / std::abs(a2 * a3));
            if (!reachable) beyond += c3 > 0.0 ? 1.0 : -1.0;
            for (int elbow : {-1, 1}) {
                IKSolution& sol = out.branch[4 * (arm > 0) + 2 * (elbow > 0) + (flip > 0)];
                sol.arm = arm;
                sol.elbow = elbow;
                sol.flip = flip;
                if (!reachable) {
                    sol.status = kBranchUnreachable;
                    continue;
                }
                any_reachable = true;
                const double th3 = elbow * std::acos(c3);
                const double th2 = std::atan2(y, x) - std::atan2(a3 * std::sin(th3), a2 + a3 * std::cos(th3));
                const double th4 = th234 - th2 - th3;
                const double phi[kJoints] = {th1, th2, th3, th4, th5, th6};
                std::uint8_t status = kIKOk;
                if (wrist_singular) status |= kWristSingular;
                if (shoulder_singular) status |= kShoulderSingular;
                if (std::abs(std::sin(th3)) <= tol_.singular) status |= kElbowSingular;
                for (int j = 0; j < kJoints; ++j) {
                    bool inside = true;
                    sol.q[j] =
                        nearest_turn_inside(limits_, tol_.limits, j, phi[j] - r[j].theta_offset, reference[j], inside);
                    if (!inside) status |= kOutOfLimits;
                }
                sol.status = status;
            }
        }
    }
    if (!any_reachable) {
        out.reach = beyond > 0.0 ? Reach::kBeyondReach : Reach::kInsideReach;
        for (auto& b : out.branch) b.q.setZero();
    }
}

std::size_t URIK::track(const Eigen::Isometry3d* poses, std::size_t n, const Vector6d& start, double max_step,
                        double* q_out, std::uint8_t* branch_out, std::uint8_t* status_out) const {
    return track_path(*this, poses, n, start, max_step, q_out, branch_out, status_out);
}

namespace {

std::variant<AnalyticIK, URIK> make_seed(const DHChain& nominal, IKClass kind, const JointLimits& limits,
                                         const IKTolerances& tol) {
    if (kind == IKClass::kUR) return URIK(nominal, limits, tol);
    return AnalyticIK(nominal, limits, tol);
}

}  // namespace

RefinedIK::RefinedIK(const DHChain& chain, const DHChain& nominal, IKClass kind, const JointLimits& limits,
                     const IKTolerances& tol, const NumericIKOptions& newton)
    : chain_(chain),
      seed_(make_seed(nominal, kind, limits, IKTolerances{tol.singular, seed_reach, tol.limits})),
      limits_(limits),
      tol_(tol),
      newton_(newton) {}

void RefinedIK::solve(const Eigen::Isometry3d& tcp, const Vector6d& reference, IKSolutions& out) const {
    const auto seed_solve = [&](const Eigen::Isometry3d& pose, const Vector6d& ref, IKSolutions& sols) {
        std::visit([&](const auto& seed) { seed.solve(pose, ref, sols); }, seed_);
    };
    seed_solve(tcp, reference, out);
    if (out.reach != Reach::kReachable) return;
    bool any_converged = false;
    IKSolutions trial;
    for (int b = 0; b < 8; ++b) {
        IKSolution& sol = out.branch[b];
        if (sol.status & kBranchUnreachable) continue;
        // Fixed point on the closed form, which keeps the branch: solve the nominal arm for the
        // pose corrected by the calibrated arm's error, target <- target * reached^-1 * tcp. It
        // converges at the rate of the (small) model difference; Newton then polishes.
        Eigen::Isometry3d target = tcp;
        for (int step = 0; step < kFixedPointSteps; ++step) {
            const Eigen::Isometry3d reached = chain_.tcp(sol.q);
            if ((reached.matrix() - tcp.matrix()).cwiseAbs().maxCoeff() <= newton_.tolerance) break;
            target = target * reached.inverse() * tcp;
            seed_solve(target, sol.q, trial);
            if (trial.reach != Reach::kReachable || (trial.branch[b].status & kBranchUnreachable)) break;
            sol.q = trial.branch[b].q;
            sol.status = trial.branch[b].status;
        }
        const NumericIKResult res = solve_numeric(chain_, limits_, tcp, sol.q, newton_);
        if (!res.converged) {
            sol.status |= kBranchUnreachable;
            continue;
        }
        any_converged = true;
        sol.q = res.q;
    }
    // Only the seed reached the pose: the calibrated arm does not (it lies beyond the boundary).
    if (!any_converged) {
        out.reach = Reach::kBeyondReach;
        for (auto& b : out.branch) b.q.setZero();
    }
}

std::size_t RefinedIK::track(const Eigen::Isometry3d* poses, std::size_t n, const Vector6d& start, double max_step,
                             double* q_out, std::uint8_t* branch_out, std::uint8_t* status_out) const {
    return track_path(*this, poses, n, start, max_step, q_out, branch_out, status_out);
}

}  // namespace servoarm
