// Tests of the C++ core on its own, without Python: DH kinematics and Jacobian, analytic IK on
// all eight branches (round trips, singular and unreachable poses, tracking), the numerical IK,
// the dynamics on Pinocchio (ABA against RNEA, mass matrix, energy, holding torques, motor side,
// payload, balancer) and the closed-loop simulator with rigid and elastic joints, with the errors
// each of them raises.
//
// Build: cmake -DSERVOARM_BUILD_TESTS=ON (ctest runs it); `make sanitize` builds and runs it
// under AddressSanitizer and UndefinedBehaviorSanitizer. Exit code 0 if every check passes.
//
// The robot is the bundled comau-nj130 (src/servoarm/model/robots/comau-nj130.yaml), its numbers
// copied by hand below: SI units, the file's degrees in radians. The controller gains are those
// of servoarm.drives.tuning's `consistent` preset for it (servoarm.drives.simulate.axis_cascades).
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "../src/atan2_pair.hpp"
#include "../src/sincos_pair.hpp"
#include "servoarm/chain_dynamics.hpp"
#include "servoarm/dynamics.hpp"
#include "servoarm/ik.hpp"
#include "servoarm/kinematics.hpp"
#include "servoarm/simulator.hpp"

using namespace servoarm;

namespace {

// -- a tiny check framework -----------------------------------------------------------------

int g_checks = 0;
int g_failures = 0;
const char* g_test = "";

void report_failure(const char* file, int line, const char* what, const std::string& detail) {
    ++g_failures;
    if (g_failures <= 50) std::fprintf(stderr, "%s:%d: [%s] %s: %s\n", file, line, g_test, what, detail.c_str());
    if (g_failures == 50) std::fprintf(stderr, "(further failures are counted, not printed)\n");
}

// CHECK(condition, message << with << values): counts, and reports a failure with the message.
#define CHECK(cond, ...)                                                                     \
    do {                                                                                     \
        ++g_checks;                                                                          \
        if (!(cond)) {                                                                       \
            std::ostringstream check_msg_;                                                   \
            check_msg_.precision(17);                                                        \
            check_msg_ << __VA_ARGS__;                                                       \
            report_failure(__FILE__, __LINE__, "CHECK(" #cond ") failed", check_msg_.str()); \
        }                                                                                    \
    } while (0)

// CHECK_THROWS(statement, "text"): the statement throws std::invalid_argument whose message
// contains the text.
#define CHECK_THROWS(stmt, text)                                                                             \
    do {                                                                                                     \
        ++g_checks;                                                                                          \
        bool thrown_ = false;                                                                                \
        std::string what_;                                                                                   \
        try {                                                                                                \
            stmt;                                                                                            \
        } catch (const std::invalid_argument& e) {                                                           \
            thrown_ = true;                                                                                  \
            what_ = e.what();                                                                                \
        }                                                                                                    \
        if (!thrown_ || what_.find(text) == std::string::npos)                                               \
            report_failure(__FILE__, __LINE__, "CHECK_THROWS(" #stmt ")",                                    \
                           std::string("expected std::invalid_argument containing '") + (text) + "', got " + \
                               (thrown_ ? "'" + what_ + "'" : std::string("no exception")));                 \
    } while (0)

constexpr double kPi = 3.14159265358979323846;
double deg(double d) { return d * (kPi / 180.0); }

std::string str(const Vector6d& v) {
    std::ostringstream s;
    s.precision(17);
    s << "[" << v.transpose() << "]";
    return s.str();
}

Eigen::Matrix3d rot_x(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }
Eigen::Matrix3d rot_y(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }
Eigen::Matrix3d rot_z(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }
/// The paper's angle set: R = Rz(C) Ry(B) Rx(A).
Eigen::Matrix3d paper_rotation(double a, double b, double c) { return rot_z(c) * rot_y(b) * rot_x(a); }

/// Angle [rad] of the rotation between two orientations.
double rotation_angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
    return Eigen::AngleAxisd(a.transpose() * b).angle();
}
double position_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
    return (a.translation() - b.translation()).norm();
}
double wrap(double x) { return std::remainder(x, 2.0 * kPi); }

// -- the robot: comau-nj130 -----------------------------------------------------------------

constexpr double kD4 = 0.7615773;  // sqrt(0.79^2 - 0.21^2)

std::array<DHRow, kJoints> nj130_rows() {
    return {{{0.40, 0.55, deg(-90), 0.0},
             {0.86, 0.0, 0.0, deg(-90)},
             {0.21, 0.0, deg(-90), 0.0},
             {0.0, kD4, deg(90), 0.0},
             {0.0, 0.0, deg(-90), 0.0},
             {0.0, 0.21, 0.0, 0.0}}};
}

/// The TCP frame is DH frame 6 turned by 180 deg about z (robot file: tool angles [0, 0, 180]).
Eigen::Isometry3d nj130_tool() {
    Eigen::Isometry3d tool = Eigen::Isometry3d::Identity();
    tool.linear() = paper_rotation(0.0, 0.0, kPi);
    return tool;
}

DHChain nj130_chain(const std::array<DHRow, kJoints>& rows = nj130_rows()) {
    return DHChain(rows, Eigen::Isometry3d::Identity(), nj130_tool());
}

JointLimits nj130_limits() {
    JointLimits l;
    const double lower[kJoints] = {-180, -60, -74.58, -200, -120, -720};
    const double upper[kJoints] = {180, 125, 75, 200, 120, 720};
    for (int j = 0; j < kJoints; ++j) {
        l.lower[j] = deg(lower[j]);
        l.upper[j] = deg(upper[j]);
    }
    return l;
}

std::array<BodyInertia, kJoints> nj130_links() {
    struct Row {
        double mass, cx, cy, cz, ixx, iyy, izz;
    };
    const Row rows[kJoints] = {{300, -0.25, 0.15, 0, 18.3, 24.0, 18.3}, {136, -0.43, 0.05, 0, 1.73, 9.4, 9.4},
                               {203, 0, 0, 0, 8.5, 8.5, 8.5},           {140, 0, -0.31158, 0, 7.55, 1.6, 7.55},
                               {40, 0, 0, 0.1, 0.42, 0.42, 0.42},       {8, 0, 0, -0.02, 0.0217, 0.0217, 0.04}};
    std::array<BodyInertia, kJoints> links;
    for (int i = 0; i < kJoints; ++i) {
        links[i].mass = rows[i].mass;
        links[i].com = Eigen::Vector3d(rows[i].cx, rows[i].cy, rows[i].cz);
        links[i].inertia = Eigen::Vector3d(rows[i].ixx, rows[i].iyy, rows[i].izz).asDiagonal();
    }
    return links;
}

struct Circuit {
    double R, L, k_e, voltage_limit;
};
const Circuit kCircuits[kJoints] = {{0.6, 6e-3, 0.82, 390}, {0.6, 6e-3, 0.82, 390}, {0.6, 6e-3, 0.82, 390},
                                    {2.0, 10e-3, 0.4, 390}, {2.0, 10e-3, 0.4, 390}, {2.0, 10e-3, 0.4, 390}};

std::array<Drive, kJoints> nj130_drives() {
    const double gear[kJoints] = {222.9961, 182.916, 179.549, 37.152, 34.4473, 80};
    const double max_speed[kJoints] = {428.1, 351.2, 344.7, 123.2, 114.2, 321.1};
    std::array<Drive, kJoints> d;
    for (int i = 0; i < kJoints; ++i) {
        const bool big = i < 3;
        d[i].gear_ratio = gear[i];
        d[i].rotor_inertia = big ? 2.0e-3 : 3.0e-4;
        d[i].torque_constant = big ? 1.23 : 0.6;
        d[i].max_current = big ? 30 : 20;
        d[i].max_torque = big ? 36.9 : 12.0;
        d[i].max_speed = max_speed[i];
        d[i].friction = GearFriction{big ? 1.0e-3 : 2.0e-4, big ? 0.3 : 0.1, 0.0, 1.0, 0.1};
    }
    return d;
}

const Eigen::Vector3d kGravity(0.0, 0.0, -9.81);

/// A balancer for the tests only (the NJ130 file has none): a spring from link 1 to link 2.
SpringBalancer test_balancer() {
    SpringBalancer b;
    b.enabled = true;
    b.point_on_link1 = Eigen::Vector3d(0.1, 0.35, 0.15);
    b.point_on_link2 = Eigen::Vector3d(-0.3, 0.05, 0.15);
    b.stiffness = 2.0e5;
    b.free_length = 0.15;
    return b;
}

/// The drive cascades of the `consistent` preset, with the explicit current loop's data (which
/// SimulationOptions::current_model = kExplicit uses).
std::array<AxisCascade, kJoints> nj130_cascades(double T_Ai = 125e-6) {
    const double K_P[kJoints] = {6.240002039457874,  15.093115801606716, 4.057262942494793,
                                 1.4339683408745765, 1.0021670668735974, 0.245};
    const auto drives = nj130_drives();
    std::array<AxisCascade, kJoints> axes;
    for (int j = 0; j < kJoints; ++j) {
        AxisCascade& a = axes[j];
        a.position.K_v = 58.82352941176472;
        a.position.speed_limit = drives[j].max_speed;
        a.speed.K_P = K_P[j];
        a.speed.T_n = 0.0025;
        a.speed.T_Gn = 0.0025;
        a.speed.torque_limit = std::min(drives[j].max_torque, drives[j].torque_constant * drives[j].max_current);
        a.current.K_m = drives[j].torque_constant;
        a.current.T_Ei = 0.000375;
        // PI by the magnitude optimum, as servoarm.drives.simulate.axis_cascades does.
        const Circuit& c = kCircuits[j];
        a.current.R = c.R;
        a.current.L = c.L;
        a.current.k_e = c.k_e;
        a.current.K_Pi = c.L / (3.0 * T_Ai);
        a.current.T_ni = c.L / c.R;
        a.current.voltage_limit = c.voltage_limit;
    }
    return axes;
}

Vector6d random_joints(std::mt19937_64& rng, const JointLimits& limits) {
    Vector6d q;
    for (int j = 0; j < kJoints; ++j)
        q[j] = std::uniform_real_distribution<double>(limits.lower[j], limits.upper[j])(rng);
    return q;
}
Vector6d random_vector(std::mt19937_64& rng, double scale) {
    Vector6d v;
    for (int j = 0; j < kJoints; ++j) v[j] = std::uniform_real_distribution<double>(-scale, scale)(rng);
    return v;
}

bool finite(const Vector6d& v) { return v.allFinite(); }

// -- kinematics -----------------------------------------------------------------------------

void test_forward_kinematics() {
    const DHChain chain = nj130_chain();
    // FK(0) = P0 = [1.37158, 0, 1.62, 0, 90 deg, 0] in the paper's angle set.
    const Eigen::Isometry3d p0 = chain.tcp(Vector6d::Zero());
    const Eigen::Vector3d p0_expected(0.40 + kD4 + 0.21, 0.0, 0.55 + 0.86 + 0.21);
    CHECK((p0.translation() - p0_expected).norm() < 1e-12, "FK(0) position " << p0.translation().transpose());
    CHECK(rotation_angle(p0.linear(), paper_rotation(0, kPi / 2, 0)) < 1e-12, "FK(0) rotation\n" << p0.linear());

    std::mt19937_64 rng(1);
    const JointLimits limits = nj130_limits();
    for (int k = 0; k < 200; ++k) {
        const Vector6d q = random_joints(rng, limits);
        const auto f = chain.frames(q);
        const Eigen::Isometry3d t = chain.tcp(q);
        CHECK(f[0].isApprox(chain.base(), 0.0), "frames[0] is the base");
        for (int i = 0; i < kJoints; ++i)
            CHECK((f[i + 1].matrix() - (f[i] * chain.link(i, q[i])).matrix()).norm() < 1e-14,
                  "frame " << i + 1 << " at q = " << str(q));
        CHECK((f[kJoints + 1].matrix() - t.matrix()).norm() < 1e-14, "last frame is the TCP at q = " << str(q));
        const Eigen::Matrix3d r = t.linear();
        CHECK((r.transpose() * r - Eigen::Matrix3d::Identity()).norm() < 1e-14 && r.determinant() > 0.0,
              "TCP rotation not orthonormal at q = " << str(q));
        CHECK((t.matrix().row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() == 0.0, "last row of the TCP pose");
    }
}

void test_jacobian() {
    const DHChain chain = nj130_chain();
    std::mt19937_64 rng(2);
    const JointLimits limits = nj130_limits();
    const double h = 1e-6;
    double worst = 0.0;
    for (int k = 0; k < 200; ++k) {
        const Vector6d q = random_joints(rng, limits);
        const Matrix6d j = chain.jacobian(q);
        Matrix6d fd;
        for (int i = 0; i < kJoints; ++i) {
            Vector6d plus = q, minus = q;
            plus[i] += h;
            minus[i] -= h;
            const Eigen::Isometry3d tp = chain.tcp(plus), tm = chain.tcp(minus);
            fd.block<3, 1>(0, i) = (tp.translation() - tm.translation()) / (2.0 * h);
            const Eigen::AngleAxisd turn(tp.linear() * tm.linear().transpose());  // world frame
            fd.block<3, 1>(3, i) = turn.angle() * turn.axis() / (2.0 * h);
        }
        const double err = (j - fd).cwiseAbs().maxCoeff();
        worst = std::max(worst, err);
        CHECK(err < 1e-7, "Jacobian against central differences: error " << err << " at q = " << str(q) << "\n"
                                                                         << j << "\n vs\n"
                                                                         << fd);
        // The angular rows are the joint axes: unit vectors.
        for (int i = 0; i < kJoints; ++i)
            CHECK(std::abs(j.block<3, 1>(3, i).norm() - 1.0) < 1e-14, "axis " << i + 1 << " not a unit vector");
    }
    std::printf("  jacobian: worst difference to central differences %.2e\n", worst);
}

// -- analytic IK ----------------------------------------------------------------------------

/// Checks that every branch is finite and consistently labelled, that every branch that reaches
/// the pose reproduces it to 1e-9 m and 1e-9 rad, and that branches inside their limits say so.
/// Returns the number of branches that reach the pose.
int check_branches(const DHChain& chain, const JointLimits& limits, const IKSolutions& sols,
                   const Eigen::Isometry3d& pose, const std::string& where, double* worst = nullptr) {
    int reaching = 0;
    for (int b = 0; b < 8; ++b) {
        const IKSolution& s = sols.branch[b];
        CHECK(finite(s.q), where << ": branch " << b << " not finite: " << str(s.q));
        CHECK(b == 4 * (s.arm > 0) + 2 * (s.elbow > 0) + (s.flip > 0) && std::abs(s.arm) == 1 &&
                  std::abs(s.elbow) == 1 && std::abs(s.flip) == 1,
              where << ": branch " << b << " has arm " << s.arm << ", elbow " << s.elbow << ", flip " << s.flip);
        if (!(s.status & kOutOfLimits))
            for (int j = 0; j < kJoints; ++j)
                CHECK(s.q[j] >= limits.lower[j] - 1e-9 && s.q[j] <= limits.upper[j] + 1e-9,
                      where << ": branch " << b << " joint " << j + 1 << " = " << s.q[j] << " outside its limits "
                            << "but not flagged");
        if (s.status & kBranchUnreachable) continue;
        ++reaching;
        const Eigen::Isometry3d t = chain.tcp(s.q);
        const double dp = position_error(t, pose), dr = rotation_angle(t.linear(), pose.linear());
        if (worst) *worst = std::max(*worst, std::max(dp, dr));
        CHECK(dp <= 1e-9 && dr <= 1e-9, where << ": branch " << b << " (status " << int(s.status) << ") q = "
                                              << str(s.q) << " misses the pose by " << dp << " m, " << dr << " rad");
        if (!(s.status & kWristSingular)) {
            const double sin5 = std::sin(s.q[4] + chain.rows()[4].theta_offset);
            CHECK((s.flip > 0) == (sin5 <= 0.0),
                  where << ": branch " << b << " FLIP " << s.flip << " with sin(theta5) " << sin5);
        }
    }
    return reaching;
}

void test_ik_round_trips() {
    const DHChain chain = nj130_chain();
    const JointLimits limits = nj130_limits();
    const AnalyticIK ik(chain, limits);
    std::mt19937_64 rng(3);
    IKSolutions sols;
    double worst_pose = 0.0, worst_joint = 0.0;
    int branches = 0;
    const int n = 3000;
    for (int k = 0; k < n; ++k) {
        const Vector6d q = random_joints(rng, limits);
        // Half with the joints themselves as reference, half with an unrelated one.
        const Vector6d reference = k % 2 ? q : random_joints(rng, limits);
        const Eigen::Isometry3d pose = chain.tcp(q);
        ik.solve(pose, reference, sols);
        const std::string where = "round trip " + std::to_string(k) + " q = " + str(q);
        CHECK(sols.reach == Reach::kReachable, where << ": reach " << int(sols.reach));
        if (sols.reach != Reach::kReachable) continue;
        branches += check_branches(chain, limits, sols, pose, where, &worst_pose);
        // One branch is q itself (up to turns of 2 pi; exactly q when it is the reference).
        double best = 1e300;
        for (const IKSolution& s : sols.branch) {
            double d = 0.0;
            for (int j = 0; j < kJoints; ++j) d = std::max(d, std::abs(k % 2 ? s.q[j] - q[j] : wrap(s.q[j] - q[j])));
            best = std::min(best, d);
        }
        worst_joint = std::max(worst_joint, best);
        CHECK(best < 1e-7, where << ": no branch within 1e-7 rad of the joints, nearest " << best);
    }
    std::printf("  ik: %d poses, %d reaching branches, worst pose error %.2e, worst joint error %.2e\n", n, branches,
                worst_pose, worst_joint);
}

/// Distance of two finite doubles in units in the last place (their representations' distance).
long long ulps_apart(double a, double b) {
    if (a == b) return 0;  // also +0 and -0
    if (std::signbit(a) != std::signbit(b)) return std::numeric_limits<long long>::max();
    long long ia, ib;
    std::memcpy(&ia, &a, sizeof ia);
    std::memcpy(&ib, &b, sizeof ib);
    return std::llabs(ia - ib);
}

void test_atan2_pair() {
    // The IK's atan2 against the C library's, which is correctly rounded but for rare cases:
    // at most 2 units in the last place apart, every quadrant, magnitude, sign of zero, and
    // near the ratios where the reduction changes (1 and tan(pi/8)).
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> unit(-1.0, 1.0), exponent(-60.0, 60.0);
    long long worst = 0;
    double worst_y = 0.0, worst_x = 0.0;
    auto check_pair = [&](double y0, double x0, double y1, double x1) {
        const Pair a = atan2_pair(Pair{y0, y1}, Pair{x0, x1});
        const double expected[2] = {std::atan2(y0, x0), std::atan2(y1, x1)};
        for (int i = 0; i < 2; ++i) {
            const long long d = ulps_apart(a[i], expected[i]);
            if (d > worst) {
                worst = d;
                worst_y = i ? y1 : y0;
                worst_x = i ? x1 : x0;
            }
        }
    };
    for (int k = 0; k < 400000; ++k) {
        const double y = unit(rng), x = unit(rng);
        const double t = 0.41421356237309503 * (1.0 + 1e-15 * unit(rng));
        check_pair(y, x, y * std::exp2(exponent(rng)), x * std::exp2(exponent(rng)));
        check_pair(x * t, x, x * (1.0 + 1e-12 * unit(rng)), -x);
    }
    const double zeros[] = {0.0, -0.0, 1.0, -1.0, 1e-300, -1e-300};
    for (double y : zeros)
        for (double x : zeros) check_pair(y, x, x, y);
    CHECK(worst <= 2, "atan2_pair(" << worst_y << ", " << worst_x << ") is " << worst << " ulp off std::atan2");
}

void test_sincos_pair() {
    // The FK's sin and cos against the C library's (correctly rounded but for rare cases): at
    // most 1 unit in the last place apart for random angles, for the 128 doubles around every
    // multiple of pi/2 up to the limit (where x - n pi/2 cancels most), for zeros and tiny
    // angles, and beyond the limit (where the C library's own are used).
    std::mt19937_64 rng(12);
    std::uniform_real_distribution<double> wide(-kSinCosPairLimit, kSinCosPairLimit), turn(-7.0, 7.0);
    long long worst = 0;
    double worst_x = 0.0;
    auto check_pair = [&](double x0, double x1) {
        Pair s, c;
        sincos_pair(Pair{x0, x1}, s, c);
        const double x[2] = {x0, x1};
        for (int i = 0; i < 2; ++i) {
            const long long d = std::max(ulps_apart(s[i], std::sin(x[i])), ulps_apart(c[i], std::cos(x[i])));
            if (d > worst) worst = d, worst_x = x[i];
        }
    };
    for (int k = 0; k < 400000; ++k) check_pair(wide(rng), turn(rng));
    const long long multiples = static_cast<long long>(kSinCosPairLimit / (kPi / 2));
    for (long long k = 0; k <= multiples; ++k) {
        double up = k * (kPi / 2), down = up;
        for (int j = 0; j < 64; ++j, up = std::nextafter(up, 2e3), down = std::nextafter(down, -2e3))
            check_pair(up, -down);
    }
    const double special[] = {0.0, -0.0, 1e-300, -1e-310, kPi / 4, -kPi / 4, kSinCosPairLimit, 2e3, -1e6};
    for (double x : special) check_pair(x, -x);
    CHECK(worst <= 1, "sincos_pair(" << worst_x << ") is " << worst << " ulp off std::sin or std::cos");
    Pair s, c;
    sincos_pair(Pair{-0.0, 0.0}, s, c);
    CHECK(std::signbit(s[0]) && !std::signbit(s[1]) && c[0] == 1.0 && c[1] == 1.0,
          "sincos_pair(-0, 0) gave sin " << s[0] << ", " << s[1] << " and cos " << c[0] << ", " << c[1]);
    sincos_pair(Pair{std::nan(""), std::numeric_limits<double>::infinity()}, s, c);
    CHECK(std::isnan(s[0]) && std::isnan(s[1]) && std::isnan(c[0]) && std::isnan(c[1]),
          "sincos_pair(NaN, inf) gave sin " << s[0] << ", " << s[1] << " and cos " << c[0] << ", " << c[1]);
}

/// The TCP pose whose wrist centre is at wc, with TCP orientation r.
Eigen::Isometry3d pose_with_wrist_centre(const Eigen::Vector3d& wc, const Eigen::Matrix3d& r) {
    const Eigen::Vector3d flange_z = r * nj130_tool().linear().transpose() * Eigen::Vector3d::UnitZ();
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = r;
    pose.translation() = wc + 0.21 * flange_z;
    return pose;
}

void test_ik_singular_poses() {
    const DHChain chain = nj130_chain();
    const JointLimits limits = nj130_limits();
    const AnalyticIK ik(chain, limits);
    IKSolutions sols;

    // Wrist singular: theta5 = 0 (and the zero pose). Only theta4 + theta6 is fixed; theta4 is
    // taken from the reference on the branch whose FLIP is the reference's.
    {
        const Vector6d q = (Vector6d() << 0.3, 0.4, -0.2, 0.7, 0.0, -0.4).finished();
        const Vector6d reference = (Vector6d() << 0.31, 0.41, -0.19, 1.1, 0.2, 0.0).finished();
        const Eigen::Isometry3d pose = chain.tcp(q);
        ik.solve(pose, reference, sols);
        CHECK(sols.reach == Reach::kReachable, "wrist singular: reach " << int(sols.reach));
        CHECK(check_branches(chain, limits, sols, pose, "wrist singular") >= 4,
              "wrist singular: the front branches reach");
        for (int b : {0, 1})  // q's ARM and ELBOW (the other branches' theta5 differ)
            CHECK(sols.branch[b].status & kWristSingular,
                  "wrist singular: branch " << b << " without the flag, status " << int(sols.branch[b].status));
        const int ref_flip = std::sin(reference[4]) <= 0.0 ? 1 : -1;           // -1 here
        const IKSolution& same = sols.branch[4 * 0 + 2 * 0 + (ref_flip > 0)];  // q is ARM = ELBOW = -1
        CHECK(std::abs(same.q[3] - reference[3]) < 1e-12, "wrist singular: theta4 " << same.q[3] << " is not the "
                                                                                    << "reference's " << reference[3]);
        for (int j : {0, 1, 2, 4})
            CHECK(std::abs(same.q[j] - q[j]) < 1e-9, "wrist singular: joint " << j + 1 << " " << str(same.q));

        ik.solve(chain.tcp(Vector6d::Zero()), Vector6d::Zero(), sols);
        CHECK(sols.branch[1].q.cwiseAbs().maxCoeff() < 1e-9 && (sols.branch[1].status & kWristSingular),
              "zero pose: branch 1 (ARM -1, ELBOW -1, FLIP +1) " << str(sols.branch[1].q) << " status "
                                                                 << int(sols.branch[1].status));
    }
    // Near the wrist singularity: flagged below |sin theta5| = 1e-6, the pose still exact.
    for (double theta5 : {1e-12, -1e-9, 1e-7, -5e-7, 2e-6, 1e-4}) {
        const Vector6d q = (Vector6d() << -0.5, 0.2, 0.3, -1.0, theta5, 2.0).finished();
        const Eigen::Isometry3d pose = chain.tcp(q);
        ik.solve(pose, q, sols);
        const std::string where = "theta5 = " + std::to_string(theta5);
        CHECK(check_branches(chain, limits, sols, pose, where) >= 4, where << ": the front branches reach");
        const bool flagged = sols.branch[0].status & kWristSingular;
        CHECK(flagged == (std::abs(theta5) < 1e-6), where << ": wrist flag " << flagged);
    }

    // Shoulder singular: the wrist centre on axis 1 (tool pointing down); theta1 comes from the
    // reference, on the front branches as it is, on the back ones turned by pi.
    {
        const Eigen::Isometry3d pose = pose_with_wrist_centre(Eigen::Vector3d(0, 0, 1.8), paper_rotation(0, kPi, 0));
        const Vector6d reference = (Vector6d() << 0.7, 0, 0, 0, -0.3, 0).finished();
        ik.solve(pose, reference, sols);
        CHECK(sols.reach == Reach::kReachable, "shoulder singular: reach " << int(sols.reach));
        const int reaching = check_branches(chain, limits, sols, pose, "shoulder singular");
        CHECK(reaching >= 4, "shoulder singular: " << reaching << " branches reach");
        for (const IKSolution& s : sols.branch) {
            if (s.status & kBranchUnreachable) continue;
            CHECK(s.status & kShoulderSingular, "shoulder singular: branch without the flag, status " << int(s.status));
            const double expected = s.arm < 0 ? 0.7 : 0.7 - kPi;
            CHECK(std::abs(s.q[0] - expected) < 1e-12, "shoulder singular: theta1 " << s.q[0] << " for ARM " << s.arm);
        }
    }

    // Elbow singular: the stretched elbow (just beyond the NJ130's theta3 range, so with wide limits).
    {
        const AnalyticIK wide(chain, JointLimits{});
        const double stretched = -std::atan2(kD4, 0.21);
        for (double delta : {0.0, 1e-9, -1e-9, 1e-7}) {
            const Vector6d q = (Vector6d() << 0.1, 0.2, stretched + delta, 0.3, 1.0, 0.2).finished();
            const Eigen::Isometry3d pose = chain.tcp(q);
            wide.solve(pose, q, sols);
            const std::string where = "stretched elbow + " + std::to_string(delta);
            CHECK(sols.reach == Reach::kReachable, where << ": reach " << int(sols.reach));
            check_branches(chain, JointLimits{}, sols, pose, where);
            // The nearest branch is q's; at the stretched elbow its two ELBOW branches coincide.
            int nearest = 0;
            for (int b = 1; b < 8; ++b)
                if ((sols.branch[b].q - q).norm() < (sols.branch[nearest].q - q).norm()) nearest = b;
            CHECK((sols.branch[nearest].q - q).cwiseAbs().maxCoeff() < 1e-6,
                  where << ": nearest branch " << str(sols.branch[nearest].q));
            CHECK(bool(sols.branch[nearest].status & kElbowSingular) == (std::abs(delta) < 1e-6),
                  where << ": elbow flag, status " << int(sols.branch[nearest].status));
        }
    }

    // The wrist centre on joint 2 of the front shoulder: only the back (ARM +1) branches reach.
    {
        const Eigen::Isometry3d pose =
            pose_with_wrist_centre(Eigen::Vector3d(0.4, 0, 0.55), paper_rotation(0, kPi / 2, 0));
        ik.solve(pose, Vector6d::Zero(), sols);
        CHECK(sols.reach == Reach::kReachable, "wrist centre on the front shoulder: reach " << int(sols.reach));
        check_branches(chain, limits, sols, pose, "wrist centre on the front shoulder");
        for (const IKSolution& s : sols.branch)
            CHECK(bool(s.status & kBranchUnreachable) == (s.arm < 0),
                  "wrist centre on the front shoulder: ARM " << s.arm << " status " << int(s.status));
    }
    // Beyond reach, and inside the shoulder offset of a variant with d2 = 0.2 m.
    {
        Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
        far.linear() = paper_rotation(0, kPi / 2, 0);
        far.translation() = Eigen::Vector3d(5, 0, 1);
        ik.solve(far, Vector6d::Zero(), sols);
        CHECK(sols.reach == Reach::kBeyondReach, "pose 5 m away: reach " << int(sols.reach));

        auto rows = nj130_rows();
        rows[1].d = 0.2;
        const DHChain offset_chain = nj130_chain(rows);
        const AnalyticIK offset_ik(offset_chain, limits);
        offset_ik.solve(pose_with_wrist_centre(Eigen::Vector3d(0, 0, 1.5), paper_rotation(0, kPi, 0)), Vector6d::Zero(),
                        sols);
        CHECK(sols.reach == Reach::kInsideShoulderOffset,
              "wrist centre on axis 1 with d2 = 0.2: reach " << int(sols.reach));
        // The same chain still round-trips.
        const Vector6d q = (Vector6d() << 0.4, -0.3, 0.5, 1.0, -0.8, 0.3).finished();
        offset_ik.solve(offset_chain.tcp(q), q, sols);
        CHECK(sols.reach == Reach::kReachable, "d2 = 0.2 round trip: reach " << int(sols.reach));
        check_branches(offset_chain, limits, sols, offset_chain.tcp(q), "d2 = 0.2 round trip");
    }
    // A chain outside the analytic class is refused with the row named.
    {
        auto rows = nj130_rows();
        rows[3].a = 0.01;
        const DHChain bent = nj130_chain(rows);
        CHECK(analytic_ik_incompatibility(bent).find("DH row 4: a") != std::string::npos,
              "incompatibility: '" << analytic_ik_incompatibility(bent) << "'");
        CHECK(analytic_ik_incompatibility(chain).empty(),
              "the NJ130 is analytic: '" << analytic_ik_incompatibility(chain) << "'");
        CHECK_THROWS(AnalyticIK(bent, limits), "DH row 4: a");
        rows = nj130_rows();
        rows[4].alpha = 0.3;
        CHECK_THROWS(AnalyticIK(nj130_chain(rows), limits), "DH row 5: alpha");
    }
}

void test_ik_track() {
    const DHChain chain = nj130_chain();
    const JointLimits limits = nj130_limits();
    const AnalyticIK ik(chain, limits);
    const std::size_t n = 300;
    const Vector6d q0 = (Vector6d() << -0.4, 0.1, 0.2, 0.5, -0.9, 1.0).finished();
    const Vector6d dq = (Vector6d() << 1.2, 0.4, -0.3, -1.0, 0.6, 3.0).finished();
    std::vector<Eigen::Isometry3d> poses(n);
    std::vector<Vector6d> path(n);
    for (std::size_t k = 0; k < n; ++k) {
        path[k] = q0 + (double(k) / double(n - 1)) * dq;
        poses[k] = chain.tcp(path[k]);
    }
    std::vector<double> q(n * kJoints, -1.0);
    std::vector<std::uint8_t> branch(n, 255), status(n, 255);
    const std::size_t solved = ik.track(poses.data(), n, q0, 0.1, q.data(), branch.data(), status.data());
    CHECK(solved == n, "track solved " << solved << " of " << n);
    double worst = 0.0;
    for (std::size_t k = 0; k < solved; ++k) {
        worst = std::max(worst, (Eigen::Map<const Vector6d>(q.data() + kJoints * k) - path[k]).cwiseAbs().maxCoeff());
        CHECK(branch[k] == branch[0] && status[k] == kIKOk,
              "track pose " << k << ": branch " << int(branch[k]) << " status " << int(status[k]));
    }
    CHECK(worst < 1e-9, "track: worst joint error " << worst);

    // Stops where no branch reaches, and where the nearest one jumps by more than max_step.
    poses[200].translation() = Eigen::Vector3d(5, 0, 1);
    CHECK(ik.track(poses.data(), n, q0, 0.1, q.data(), branch.data(), status.data()) == 200, "track stops at 200");
    CHECK(ik.track(poses.data(), n, q0, 1e-3, q.data(), branch.data(), status.data()) == 1, "track stops at 1");
    CHECK(ik.track(poses.data(), 0, q0, 0.1, q.data(), branch.data(), status.data()) == 0, "track of no poses");
}

void test_numeric_ik() {
    const JointLimits limits = nj130_limits();
    auto rows = nj130_rows();
    rows[3].a = 0.01;  // not analytic any more
    for (const DHChain& chain : {nj130_chain(), nj130_chain(rows)}) {
        std::mt19937_64 rng(4);
        for (int k = 0; k < 50; ++k) {
            Vector6d q = random_joints(rng, limits);
            q[4] = std::copysign(std::max(std::abs(q[4]), 0.3), q[4]);  // away from the wrist singularity
            const Eigen::Isometry3d pose = chain.tcp(q);
            const NumericIKResult r = solve_numeric(chain, limits, pose, q + random_vector(rng, 0.05));
            const Eigen::Isometry3d t = chain.tcp(r.q);
            CHECK(r.converged && position_error(t, pose) < 1e-9 && rotation_angle(t.linear(), pose.linear()) < 1e-9,
                  "numeric IK " << k << " from near q = " << str(q) << ": converged " << r.converged << " after "
                                << r.iterations << ", errors " << r.position_error << " m " << r.rotation_error
                                << " rad");
        }
        // Unreachable: stops after max_iterations, finite and inside the limits.
        Eigen::Isometry3d far = chain.tcp(Vector6d::Zero());
        far.translation() = Eigen::Vector3d(5, 0, 1);
        NumericIKOptions options;
        options.max_iterations = 60;
        const NumericIKResult r = solve_numeric(chain, limits, far, Vector6d::Zero(), options);
        CHECK(!r.converged && r.iterations == 60 && finite(r.q) && r.position_error > 2.0,
              "numeric IK of an unreachable pose: converged " << r.converged << ", " << r.iterations
                                                              << " iterations, q " << str(r.q) << ", error "
                                                              << r.position_error);
        for (int j = 0; j < kJoints; ++j)
            CHECK(r.q[j] >= limits.lower[j] && r.q[j] <= limits.upper[j], "numeric IK leaves the limits: " << str(r.q));
    }
}

// -- dynamics -------------------------------------------------------------------------------

DynamicsModel make_nj130_model(const SpringBalancer& balancer = SpringBalancer{}) {
    return DynamicsModel(nj130_chain(), nj130_links(), kGravity, nj130_drives(), balancer);
}

void test_holding_torque() {
    const DynamicsModel model = make_nj130_model();
    Dynamics dyn(model);
    const Vector6d tau = dyn.holding_torque(Vector6d::Zero());
    // The robot file's calibration: joint torques at P0, and the paper's Table 4 on the motor side.
    const double joint[kJoints] = {0, -1097.50, -1030.79, 0, -54.151, 0};
    const double table4[kJoints] = {0, -6, -5.741, 0, -1.572, 0};
    const auto drives = nj130_drives();
    for (int j = 0; j < kJoints; ++j) {
        CHECK(std::abs(tau[j] - joint[j]) < 0.01, "holding torque at P0, joint " << j + 1 << ": " << tau[j]);
        CHECK(std::abs(tau[j] / drives[j].gear_ratio - table4[j]) < 1e-3,
              "Table 4, axis " << j + 1 << ": " << tau[j] / drives[j].gear_ratio << " Nm, the paper " << table4[j]);
    }
    const Matrix6d m = dyn.mass_matrix(Vector6d::Zero());
    CHECK(std::abs(m(0, 0) - 288.418) < 0.01, "M11(P0) = " << m(0, 0) << " kg m^2, the robot file says 288.418");
    // At rest the motor torque is the holding torque through the gear (no friction at w = 0).
    const Vector6d motor = dyn.motor_torque(Vector6d::Zero(), Vector6d::Zero(), Vector6d::Zero());
    for (int j = 0; j < kJoints; ++j)
        CHECK(std::abs(motor[j] - tau[j] / drives[j].gear_ratio) < 1e-12, "motor holding torque axis " << j + 1);
}

void check_dynamics_identities(Dynamics& dyn, const std::string& name, bool balancer) {
    std::mt19937_64 rng(5);
    const JointLimits limits = nj130_limits();
    double worst_id = 0.0, worst_fd = 0.0;
    for (int k = 0; k < 100; ++k) {
        const Vector6d q = random_joints(rng, limits), v = random_vector(rng, 2.0);
        const Vector6d tau = random_vector(rng, 1500.0), a0 = random_vector(rng, 5.0);
        const std::string where = name + " q = " + str(q) + " v = " + str(v);
        // ABA and RNEA are inverse to each other.
        const Vector6d a = dyn.forward_dynamics(q, v, tau);
        const double e_id =
            (dyn.inverse_dynamics(q, v, a) - tau).cwiseAbs().maxCoeff() / (1.0 + tau.cwiseAbs().maxCoeff());
        const Vector6d a_back = dyn.forward_dynamics(q, v, dyn.inverse_dynamics(q, v, a0));
        const double e_fd = (a_back - a0).cwiseAbs().maxCoeff() / (1.0 + a0.cwiseAbs().maxCoeff());
        worst_id = std::max(worst_id, e_id);
        worst_fd = std::max(worst_fd, e_fd);
        CHECK(finite(a) && e_id < 1e-9, where << ": RNEA(ABA(tau)) - tau, relative " << e_id);
        CHECK(e_fd < 1e-9, where << ": ABA(RNEA(a)) - a, relative " << e_fd);
        // The mass matrix: symmetric, positive definite, and M a + h(q, v) = RNEA(q, v, a).
        const Matrix6d m = dyn.mass_matrix(q);
        CHECK(m == m.transpose(), where << ": M not symmetric\n" << m);
        const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(m);
        CHECK(eig.info() == Eigen::Success && eig.eigenvalues().minCoeff() > 1e-3,
              where << ": M not positive definite, eigenvalues " << eig.eigenvalues().transpose());
        const Vector6d h = dyn.inverse_dynamics(q, v, Vector6d::Zero());
        const Vector6d id = dyn.inverse_dynamics(q, v, a0);
        CHECK((m * a0 + h - id).cwiseAbs().maxCoeff() < 1e-9 * (1.0 + id.cwiseAbs().maxCoeff()),
              where << ": M a + h != RNEA");
        // Kinetic energy 1/2 v' M v; holding torque = RNEA at rest = gradient of the potential energy.
        const double ke = dyn.kinetic_energy(q, v);
        CHECK(std::abs(ke - 0.5 * v.dot(m * v)) < 1e-10 * (1.0 + ke), where << ": kinetic energy " << ke);
        const Vector6d hold = dyn.holding_torque(q);
        CHECK((hold - dyn.inverse_dynamics(q, Vector6d::Zero(), Vector6d::Zero())).cwiseAbs().maxCoeff() < 1e-9,
              where << ": holding torque " << str(hold));
        if (k < 20) {
            Vector6d grad;
            const double dq = 1e-6;
            for (int j = 0; j < kJoints; ++j) {
                Vector6d plus = q, minus = q;
                plus[j] += dq;
                minus[j] -= dq;
                grad[j] = (dyn.potential_energy(plus) - dyn.potential_energy(minus)) / (2.0 * dq);
            }
            CHECK((grad - hold).cwiseAbs().maxCoeff() < 1e-4 * (1.0 + hold.cwiseAbs().maxCoeff()),
                  where << ": holding torque " << str(hold) << " is not the gradient of the potential " << str(grad));
        }
        // The balancer acts on axis 2 only.
        const Vector6d spring = dyn.balancer_torque(q);
        CHECK(spring[0] == 0.0 && spring.tail<4>().isZero(0.0) && (balancer || spring[1] == 0.0),
              where << ": balancer torque " << str(spring));
        // Motor side: forward dynamics of the motor torques of a motion give its accelerations.
        const Vector6d tm = dyn.motor_torque(q, v, a0);
        const Vector6d a_motor = dyn.forward_dynamics_motor(q, v, tm);
        CHECK((a_motor - a0).cwiseAbs().maxCoeff() < 1e-8 * (1.0 + a0.cwiseAbs().maxCoeff()),
              where << ": motor-side round trip " << str(a_motor) << " vs " << str(a0));
        // The elastic model (the rotors of the rigid axes only): M_elastic a + h(q, v) = tau + balancer.
        const Vector6d a_elastic = dyn.forward_dynamics_elastic(q, v, tau);
        const Vector6d residual = dyn.mass_matrix_elastic(q) * a_elastic + h - tau;
        CHECK(finite(a_elastic) && residual.cwiseAbs().maxCoeff() < 1e-9 * (1.0 + tau.cwiseAbs().maxCoeff()),
              where << ": elastic forward dynamics " << str(a_elastic) << ", residual " << str(residual));
    }
    std::printf("  %s: worst relative RNEA(ABA) error %.2e, ABA(RNEA) error %.2e\n", name.c_str(), worst_id, worst_fd);
}

void test_dynamics_identities() {
    const DynamicsModel model = make_nj130_model();
    Dynamics dyn(model);
    check_dynamics_identities(dyn, "nj130", false);
    const DynamicsModel balanced_model = make_nj130_model(test_balancer());
    Dynamics balanced(balanced_model);
    check_dynamics_identities(balanced, "nj130 with balancer", true);
    auto drives = nj130_drives();  // elastic axes 2 and 5: their rotors leave the elastic model
    drives[1].elasticity.stiffness = 5e6;
    drives[4].elasticity.stiffness = 2e4;
    const DynamicsModel elastic_model(nj130_chain(), nj130_links(), kGravity, drives, test_balancer());
    Dynamics elastic(elastic_model);
    check_dynamics_identities(elastic, "nj130 with elastic axes 2 and 5", true);
    CHECK(balanced.balancer_torque(Vector6d::Zero())[1] != 0.0, "the balancer acts at P0");

    // A payload changes the holding torques of a workspace; the model, and a workspace without
    // one, stay exactly as they were.
    BodyInertia payload;
    payload.mass = 50.0;
    payload.com = Eigen::Vector3d(0, 0, 0.1);
    payload.inertia = Eigen::Vector3d(0.3, 0.3, 0.2).asDiagonal();
    const Vector6d q = (Vector6d() << 0.3, 0.5, -0.4, 0.2, 0.8, -0.1).finished();
    const Vector6d bare = dyn.holding_torque(q);
    Dynamics with_payload(model, payload);
    const Vector6d loaded = with_payload.holding_torque(q);
    CHECK(std::abs(loaded[1]) > std::abs(bare[1]) + 100.0, "payload: axis 2 " << bare[1] << " -> " << loaded[1]);
    check_dynamics_identities(with_payload, "nj130 with 50 kg payload", false);
    CHECK(dyn.holding_torque(q) == bare, "the workspace without payload changed: " << str(dyn.holding_torque(q)));
    Dynamics again(model, BodyInertia{});
    CHECK(again.holding_torque(q) == bare, "a new workspace: " << str(again.holding_torque(q)) << " vs " << str(bare));
}

void test_dynamics_errors() {
    auto drives = nj130_drives();
    drives[0].gear_ratio = 0.0;
    CHECK_THROWS(DynamicsModel(nj130_chain(), nj130_links(), kGravity, drives, SpringBalancer{}), "drive 1");
    drives = nj130_drives();
    drives[2].rotor_inertia = -1e-3;
    CHECK_THROWS(DynamicsModel(nj130_chain(), nj130_links(), kGravity, drives, SpringBalancer{}), "drive 3");
    drives = nj130_drives();
    drives[4].friction.viscous = std::nan("");
    CHECK_THROWS(DynamicsModel(nj130_chain(), nj130_links(), kGravity, drives, SpringBalancer{}),
                 "drive 5 has a non-finite value");
    auto links = nj130_links();
    links[1].com.y() = INFINITY;
    CHECK_THROWS(DynamicsModel(nj130_chain(), links, kGravity, nj130_drives(), SpringBalancer{}),
                 "link 2 has a non-finite value");
    const DynamicsModel model = make_nj130_model();
    BodyInertia payload;
    payload.mass = std::nan("");
    CHECK_THROWS(Dynamics(model, payload), "payload has a non-finite value");
}

void test_chain_dynamics_errors() {
    std::array<JointPlacement, kJoints> joints;
    std::array<SpatialInertia, kJoints> bodies;
    const Vector6d armature = Vector6d::Constant(0.1);
    CHECK(finite(ChainDynamics(joints, bodies, armature, kGravity)
                     .forward_dynamics(Vector6d::Zero(), Vector6d::Zero(), Vector6d::Ones())),
          "massless bodies with armature");
    joints[2].rotation(0, 1) = 0.1;
    CHECK_THROWS(ChainDynamics(joints, bodies, armature, kGravity), "joint 3: the placement needs");
    joints[2].rotation = -Eigen::Matrix3d::Identity();  // a reflection
    CHECK_THROWS(ChainDynamics(joints, bodies, armature, kGravity), "joint 3: the placement needs");
    joints[2] = JointPlacement{};
    bodies[4].mass = -1.0;
    CHECK_THROWS(ChainDynamics(joints, bodies, armature, kGravity), "joint 5: the body needs a finite mass >= 0");
    bodies[4].mass = 1.0;
    bodies[4].rotational(1, 1) = NAN;
    CHECK_THROWS(ChainDynamics(joints, bodies, armature, kGravity), "joint 5: the body needs");
    bodies[4] = SpatialInertia{};
    Vector6d bad = armature;
    bad[0] = -0.1;
    CHECK_THROWS(ChainDynamics(joints, bodies, bad, kGravity), "joint 1: the armature must be finite and >= 0");
    CHECK_THROWS(ChainDynamics(joints, bodies, armature, Eigen::Vector3d(0, 0, INFINITY)), "gravity must be finite");
}

// -- simulator ------------------------------------------------------------------------------

const Vector6d kHoldPose = (Vector6d() << 0.2, 0.3, -0.2, 0.1, 0.5, 0.0).finished();

/// n joint targets (row-major (n, 6)) from q0 to q1, linear.
std::vector<double> ramp(const Vector6d& q0, const Vector6d& q1, std::size_t n) {
    std::vector<double> t(n * kJoints);
    for (std::size_t k = 0; k < n; ++k)
        for (int j = 0; j < kJoints; ++j)
            t[k * kJoints + j] = q0[j] + (n > 1 ? double(k) / double(n - 1) : 0.0) * (q1[j] - q0[j]);
    return t;
}

/// Checks the log's sizes, times and finiteness; returns the largest |following error| per axis.
Vector6d check_log(const SimulationLog& log, std::size_t expected_samples, double dt, const std::string& where) {
    CHECK(log.samples == expected_samples, where << ": " << log.samples << " samples, expected " << expected_samples);
    CHECK(log.t.size() == log.samples && log.saturation.size() == log.samples * kJoints,
          where << ": the log is cut to its samples");
    const std::size_t n = std::min(log.samples, log.t.size());
    for (const auto* channel : {&log.q, &log.v, &log.a, &log.q_ref, &log.following_error, &log.motor_torque,
                                &log.current, &log.speed_ref, &log.motor_speed, &log.torque_command})
        CHECK(channel->size() == n * kJoints, where << ": a channel holds " << channel->size() << " values");
    Vector6d worst = Vector6d::Zero();
    bool all_finite = true;
    for (std::size_t k = 0; k < n; ++k) {
        CHECK(std::abs(log.t[k] - double(k) * dt) < 1e-12, where << ": t[" << k << "] = " << log.t[k]);
        for (int j = 0; j < kJoints; ++j) {
            const std::size_t c = k * kJoints + j;
            for (const auto* channel : {&log.q, &log.v, &log.a, &log.motor_torque, &log.current, &log.torque_command})
                all_finite = all_finite && std::isfinite((*channel)[c]);
            CHECK(std::abs(log.following_error[c] - (log.q_ref[c] - log.q[c])) < 1e-15, where << ": following error");
            worst[j] = std::max(worst[j], std::abs(log.following_error[c]));
        }
    }
    CHECK(all_finite, where << ": the log has a non-finite value");
    return worst;
}

Vector6d last_error(const SimulationLog& log) {
    return Eigen::Map<const Vector6d>(log.following_error.data() + kJoints * (log.samples - 1)).cwiseAbs();
}

void test_simulator_holds_a_pose() {
    const DynamicsModel model = make_nj130_model();
    Dynamics dyn(model);
    const JointLimits limits = nj130_limits();
    const std::size_t n = 51;  // 0.2 s: 1600 steps of T_Ai
    const std::vector<double> targets = ramp(kHoldPose, kHoldPose, n);
    SimulationOptions opt;
    // Started from the holding torques, the robot stays put.
    {
        Simulator sim(dyn, nj130_cascades(), SampleTimes{}, opt, limits);
        const SimulationLog log = sim.run(targets.data(), nullptr, nullptr, n);
        CHECK(log.error.empty(), "hold: " << log.error);
        const Vector6d worst = check_log(log, 1601, SampleTimes{}.speed, "hold");
        CHECK(worst.maxCoeff() < 1e-9, "hold from the holding torques: following error " << str(worst));
    }
    // Started from zero torque the arm first sags, then the speed controllers' integrals catch it.
    opt.start_from_holding = false;
    Simulator sim(dyn, nj130_cascades(), SampleTimes{}, opt, limits);
    const SimulationLog log = sim.run(targets.data(), nullptr, nullptr, n);
    CHECK(log.error.empty(), "sag: " << log.error);
    const Vector6d worst = check_log(log, 1601, SampleTimes{}.speed, "sag");
    CHECK(worst.maxCoeff() < 1e-3 && worst[1] > 1e-6, "sag: largest following error " << str(worst));
    CHECK(last_error(log).maxCoeff() < 1e-7, "sag: final following error " << str(last_error(log)));
    for (std::size_t c = 0; c < log.samples * kJoints; ++c)
        CHECK(log.saturation[c] == 0, "sag: saturation bits " << int(log.saturation[c]) << " at " << c);
    // The same run again is bit for bit the same.
    Simulator again(dyn, nj130_cascades(), SampleTimes{}, opt, limits);
    const SimulationLog log2 = again.run(targets.data(), nullptr, nullptr, n);
    CHECK(log2.samples == log.samples && log2.q == log.q && log2.current == log.current &&
              log2.torque_command == log.torque_command,
          "the same simulation twice differs");
}

void test_simulator_moves() {
    const DynamicsModel model = make_nj130_model();
    Dynamics dyn(model);
    const JointLimits limits = nj130_limits();
    const Vector6d q1 = kHoldPose + (Vector6d() << 0.05, 0.05, -0.05, 0.1, 0.1, 0.1).finished();
    const std::size_t n = 26;  // 0.1 s of move, then 0.3 s to settle
    const std::vector<double> targets = ramp(kHoldPose, q1, n);
    // The targets' speeds and accelerations for the feedforward: constant speed, no acceleration.
    std::vector<double> speeds(n * kJoints), accelerations(n * kJoints, 0.0);
    for (std::size_t k = 0; k < n; ++k)
        for (int j = 0; j < kJoints; ++j) speeds[k * kJoints + j] = k + 1 < n ? (q1[j] - kHoldPose[j]) / 0.1 : 0.0;

    struct Case {
        const char* name;
        SimulationOptions opt;
        bool feedforward;
    };
    std::vector<Case> cases;
    SimulationOptions base;
    base.settle_time = 0.3;
    cases.push_back({"euler", base, false});
    SimulationOptions rk4 = base;
    rk4.integrator = SimulationOptions::kRK4;
    rk4.substeps = 2;
    rk4.log_every = 3;
    cases.push_back({"rk4, 2 substeps, every 3rd sample logged", rk4, false});
    SimulationOptions explicit_loop = base;
    explicit_loop.fine_interpolation = true;
    explicit_loop.current_model = CurrentLoop::kExplicit;
    cases.push_back({"explicit current loop, fine interpolation", explicit_loop, false});
    SimulationOptions ff = base;
    ff.torque_feedforward = 1.0;
    ff.speed_feedforward_lead = 0.0075;
    ff.torque_feedforward_lead = 0.0065;
    ff.velocity_feedforward = 1.0;
    cases.push_back({"torque and speed feedforward", ff, true});

    for (const Case& c : cases) {
        Simulator sim(dyn, nj130_cascades(), SampleTimes{}, c.opt, limits);
        const SimulationLog log = sim.run(targets.data(), c.feedforward ? speeds.data() : nullptr,
                                          c.feedforward ? accelerations.data() : nullptr, n);
        CHECK(log.error.empty(), c.name << ": " << log.error);
        const std::size_t steps = (n - 1) * 32 + 2400;
        const Vector6d worst =
            check_log(log, steps / c.opt.log_every + 1, SampleTimes{}.speed * c.opt.log_every, c.name);
        CHECK(worst.maxCoeff() < 0.05, c.name << ": largest following error " << str(worst));
        CHECK(last_error(log).maxCoeff() < 1e-5, c.name << ": final following error " << str(last_error(log)));
        std::printf("  simulator, %s: largest following error %.2e rad, final %.2e rad\n", c.name, worst.maxCoeff(),
                    last_error(log).maxCoeff());
    }
}

void test_simulator_flags() {
    const DynamicsModel model = make_nj130_model();
    Dynamics dyn(model);
    const std::size_t n = 26;
    const std::vector<double> targets = ramp(kHoldPose, kHoldPose, n);
    // A joint outside its limits is flagged, not stopped.
    JointLimits narrow = nj130_limits();
    narrow.upper[0] = 0.1;  // below kHoldPose[0]
    Simulator sim(dyn, nj130_cascades(), SampleTimes{}, SimulationOptions{}, narrow);
    SimulationLog log = sim.run(targets.data(), nullptr, nullptr, n);
    CHECK(log.error.empty(), "joint limit: " << log.error);
    bool flagged = true;
    for (std::size_t k = 0; k < log.samples; ++k)
        flagged =
            flagged && (log.saturation[k * kJoints] & kJointLimit) && !(log.saturation[k * kJoints + 1] & kJointLimit);
    CHECK(flagged, "joint limit: axis 1 is not flagged in every sample (or axis 2 is)");
    // A torque limit below the holding torque saturates (and the arm sags).
    auto axes = nj130_cascades();
    axes[1].speed.torque_limit = 1.0;
    Simulator weak(dyn, axes, SampleTimes{}, SimulationOptions{}, nj130_limits());
    log = weak.run(targets.data(), nullptr, nullptr, n);
    bool saturated = false;
    for (std::size_t k = 1; k < log.samples; ++k)
        saturated = saturated || (log.saturation[k * kJoints + 1] & kTorqueLimit);
    CHECK(saturated, "torque limit: axis 2 never flagged");
    CHECK(log.samples > 0 && last_error(log)[1] > 1e-3, "torque limit: axis 2 does not sag: " << str(last_error(log)));
    // A single target with no settle time: one sample.
    Simulator single(dyn, nj130_cascades(), SampleTimes{}, SimulationOptions{}, nj130_limits());
    log = single.run(targets.data(), nullptr, nullptr, 1);
    CHECK(log.samples == 1 && log.error.empty(),
          "one target: " << log.samples << " samples, error '" << log.error << "'");
}

void test_simulator_progress() {
    const DynamicsModel model = make_nj130_model();
    Dynamics dyn(model);
    const std::size_t n = 51;
    const std::vector<double> targets = ramp(kHoldPose, kHoldPose, n);
    Simulator sim(dyn, nj130_cascades(), SampleTimes{}, SimulationOptions{}, nj130_limits());
    std::vector<double> times;
    const SimulationLog log = sim.run(targets.data(), nullptr, nullptr, n, [&](double t) {
        times.push_back(t);
        return t < 0.05;
    });
    // Asked every kProgressEvery samples of T_Ax (0.1 s); stopped at the second call.
    CHECK(times.size() == 2 && times[0] == 0.0 && std::abs(times[1] - double(kProgressEvery) * 4e-3) < 1e-12,
          "progress: " << times.size() << " calls, the last at t = " << (times.empty() ? -1.0 : times.back()));
    CHECK(log.interrupted && log.error.find("the simulation was stopped at t = 0.1 s") != std::string::npos,
          "progress: interrupted " << log.interrupted << ", error '" << log.error << "'");
    CHECK(log.samples == kProgressEvery * 32, "progress: " << log.samples << " samples kept");
    check_log(log, kProgressEvery * 32, SampleTimes{}.speed, "progress");  // cut to the rows written
}

void test_simulator_divergence() {
    const DynamicsModel model = make_nj130_model();
    Dynamics dyn(model);
    const std::size_t n = 21;
    const std::vector<double> targets = ramp(kHoldPose, kHoldPose, n);
    auto axes = nj130_cascades();
    axes[1].speed.K_P = -50.0;  // positive feedback, without a torque limit
    axes[1].speed.torque_limit = 0.0;
    SimulationOptions opt;
    opt.start_from_holding = false;
    opt.settle_time = 1.0;
    Simulator sim(dyn, axes, SampleTimes{}, opt, nj130_limits());
    const SimulationLog log = sim.run(targets.data(), nullptr, nullptr, n);
    CHECK(log.error.find("the simulation diverged at t = ") != std::string::npos &&
              log.error.find(" on axis ") != std::string::npos,
          "divergence: error '" << log.error << "'");
    CHECK(log.samples > 10 && log.samples < 8641, "divergence: " << log.samples << " samples kept");
    CHECK(log.q.size() == log.samples * kJoints && log.t.size() == log.samples,
          "divergence: the log is cut to its " << log.samples << " samples");
    // The log up to the divergence is kept: times and the first samples as they were.
    for (std::size_t k = 0; k < log.samples; ++k)
        CHECK(std::abs(log.t[k] - double(k) * SampleTimes{}.speed) < 1e-12,
              "divergence: t[" << k << "] = " << log.t[k]);
    for (std::size_t c = 0; c + kJoints < log.samples * kJoints; ++c)
        CHECK(std::isfinite(log.q[c]) && std::isfinite(log.v[c]),
              "divergence: non-finite state before the stop at " << c);
}

void test_simulator_errors() {
    const DynamicsModel model = make_nj130_model();
    Dynamics dyn(model);
    const JointLimits limits = nj130_limits();
    const auto axes = nj130_cascades();
    auto options = [](auto change) {
        SimulationOptions o;
        change(o);
        return o;
    };
    const std::vector<double> one_target = ramp(kHoldPose, kHoldPose, 1);
    auto make_with = [&](const SampleTimes& times, const SimulationOptions& o) {
        Simulator sim(dyn, axes, times, o, limits);  // the errors are the constructor's; run() must not get there
        sim.run(one_target.data(), nullptr, nullptr, 1);
    };
    auto make = [&](const SimulationOptions& o) { make_with(SampleTimes{}, o); };
    auto times = [](auto change) {
        SampleTimes t;
        change(t);
        return t;
    };
    auto with_times = [&](const SampleTimes& t) { make_with(t, SimulationOptions{}); };
    const double nan = std::nan(""), inf = INFINITY;
    CHECK_THROWS(with_times(times([](SampleTimes& t) { t.speed = 1.5 * t.current; })), "the speed sample time must be");
    CHECK_THROWS(with_times(times([](SampleTimes& t) { t.position = 4.1e-3; })), "the position sample time must be");
    CHECK_THROWS(with_times(times([](SampleTimes& t) { t.position = 1e-4; })), "the position sample time must be");
    CHECK_THROWS(with_times(times([](SampleTimes& t) { t.current = 0.0; })), "the speed sample time must be");
    CHECK_THROWS(with_times(times([](SampleTimes& t) { t.current = -125e-6; })), "the speed sample time must be");
    CHECK_THROWS(with_times(times([&](SampleTimes& t) { t.current = nan; })), "sample time");
    CHECK_THROWS(with_times(times([&](SampleTimes& t) { t.speed = nan; })), "sample time");
    CHECK_THROWS(with_times(times([&](SampleTimes& t) { t.position = nan; })), "sample time");
    CHECK_THROWS(with_times(times([&](SampleTimes& t) { t.position = inf; })), "sample time");
    CHECK_THROWS(with_times(times([](SampleTimes& t) { t.position = 1e6; })), "sample time");  // 8e9 speed samples
    CHECK_THROWS(make(options([](SimulationOptions& o) { o.substeps = 0; })), "substeps and log_every must be >= 1");
    CHECK_THROWS(make(options([](SimulationOptions& o) { o.log_every = -2; })), "substeps and log_every must be >= 1");
    CHECK_THROWS(make(options([](SimulationOptions& o) { o.settle_time = -1.0; })), "settle_time must be >= 0");
    CHECK_THROWS(make(options([&](SimulationOptions& o) { o.settle_time = nan; })), "settle_time must be >= 0");
    CHECK_THROWS(make(options([&](SimulationOptions& o) { o.settle_time = inf; })), "settle_time");
    CHECK_THROWS(make(options([&](SimulationOptions& o) { o.settle_time = 1e300; })), "settle_time");
    CHECK_THROWS(make(options([](SimulationOptions& o) { o.speed_feedforward_lead = -1e-3; })), "feedforward leads");
    CHECK_THROWS(make(options([&](SimulationOptions& o) { o.torque_feedforward_lead = nan; })), "feedforward leads");
    CHECK_THROWS(make(options([](SimulationOptions& o) { o.velocity_feedforward = 1.5; })), "must lie in [0, 1]");
    CHECK_THROWS(make(options([&](SimulationOptions& o) { o.torque_feedforward = nan; })), "must lie in [0, 1]");

    auto with_axes = [&](auto change, CurrentLoop::Model current_model = CurrentLoop::kEquivalent) {
        auto a = nj130_cascades();
        change(a);
        SimulationOptions o;
        o.current_model = current_model;
        Simulator sim(dyn, a, SampleTimes{}, o, limits);
    };
    CHECK_THROWS(with_axes([](auto& a) { a[3].current.T_Ei = 0.0; }), "axis 4: the current loop needs T_Ei > 0");
    CHECK_THROWS(with_axes([](auto& a) { a[0].current.K_m = 0.0; }), "axis 1: K_m must be > 0");
    CHECK_THROWS(with_axes([](auto& a) { a[2].current.R = 0.0; }, CurrentLoop::kExplicit),
                 "axis 3: the current loop needs");

    // Friction too stiff for the step: the message says how many substeps it needs.
    auto stiff = [&](double smoothing_speed) {
        auto drives = nj130_drives();
        drives[5].friction.smoothing_speed = smoothing_speed;
        const DynamicsModel stiff_model(nj130_chain(), nj130_links(), kGravity, drives, SpringBalancer{});
        Dynamics d(stiff_model);
        Simulator sim(d, axes, SampleTimes{}, SimulationOptions{}, limits);
    };
    CHECK_THROWS(stiff(1e-3), "axis 6: the gear friction is too stiff for the step of 0.000125 s");
    CHECK_THROWS(stiff(1e-3), "or give a larger smoothing_speed, or substeps >= 42");
    CHECK_THROWS(stiff(1e-12), "axis 6: the gear friction is too stiff");
    CHECK_THROWS(stiff(0.0), "axis 6: the gear friction is too stiff");

    Simulator sim(dyn, axes, SampleTimes{}, SimulationOptions{}, limits);
    CHECK_THROWS(sim.run(nullptr, nullptr, nullptr, 0), "at least one joint target is needed");
}

struct Test {
    const char* name;
    void (*run)();
};

}  // namespace

// -- elastic joints -------------------------------------------------------------------------

void test_dead_zone() {
    JointElasticity e;
    e.stiffness = 1e6;
    e.backlash = 2e-4;
    const double half = 1e-4;
    double last = -INFINITY;
    for (int i = -2000; i <= 2000; ++i) {
        const double x = i * 1e-6;  // -2 mrad .. 2 mrad, through the play
        const double y = e.dead_zone(x);
        CHECK(y == -e.dead_zone(-x), "dead zone not odd at " << x);
        CHECK(y > last, "dead zone not increasing at " << x << ": " << y << " after " << last);
        CHECK(std::abs(y - x) <= half, "dead zone " << y << " more than b/2 from x = " << x);
        const double d = 1e-9, slope = (e.dead_zone_energy(x + d) - e.dead_zone_energy(x - d)) / (2 * d);
        CHECK(std::abs(slope - y) <= 1e-9 * std::max(1e-6, std::abs(y)) + 1e-15,
              "the energy's slope " << slope << " is not the dead zone " << y << " at " << x);
        CHECK(std::abs(e.dead_zone(e.dead_zone_inverse(y)) - y) <= 1e-15, "inverse of " << y);
        last = y;
    }
    // Far beyond the play phi(x) = x - b/2 + (b/2) e^2 / (2 (x^2 - b^2/4)) to leading order.
    const double width = e.smoothing(), far = 1e-2;
    CHECK(std::abs(e.dead_zone(far) - (far - half)) < 1.01 * half * width * width / (2 * (far * far - half * half)),
          "far beyond the play: " << e.dead_zone(far));
    CHECK(std::abs(e.dead_zone(0.5 * half)) < 0.02 * half, "inside the play: " << e.dead_zone(0.5 * half));
    CHECK(e.dead_zone_energy(0.0) == 0.0, "energy at rest " << e.dead_zone_energy(0.0));
    JointElasticity none;
    none.stiffness = 1e6;
    for (const double x : {-1e-3, 0.0, 3e-7, 0.2})
        CHECK(none.dead_zone(x) == x && none.dead_zone_inverse(x) == x && none.dead_zone_energy(x) == 0.5 * x * x,
              "without play phi(x) = x, at " << x);
}

std::array<Drive, kJoints> elastic_nj130_drives(double stiffness_scale) {
    auto drives = nj130_drives();
    const double c[kJoints] = {5e6, 5e6, 3e6, 2e4, 2e4, 2e4};
    const double d[kJoints] = {2e4, 1.6e4, 8e3, 80, 70, 28};  // damping ratios of about 0.5
    for (int j = 0; j < kJoints; ++j) drives[j].elasticity = JointElasticity{stiffness_scale * c[j], d[j], 0.0, false};
    return drives;
}

void test_log_storage() {
    // A channel of a megabyte or more sits on 2 MiB blocks; a later run of the same size takes
    // the blocks the earlier one freed (LogBlocks) and writes the same values into them.
    const DynamicsModel model = make_nj130_model();
    Dynamics dyn(model);
    const std::size_t n = 2;
    const std::vector<double> targets = ramp(kHoldPose, kHoldPose, n);
    SimulationOptions opt;
    opt.settle_time = 3.0;  // 24,033 rows: 1.15 MB per channel
    Simulator sim(dyn, nj130_cascades(), SampleTimes{}, opt, nj130_limits());
    std::vector<double> first_q, first_current;
    const double* first_block = nullptr;
    {
        const SimulationLog log = sim.run(targets.data(), nullptr, nullptr, n);
        CHECK(log.samples == 24033 && !log.elastic, "log storage: " << log.samples << " rows");
        CHECK(reinterpret_cast<std::uintptr_t>(log.q.data()) % (std::size_t(1) << 21) == 0,
              "log storage: q is not on a 2 MiB boundary");
        first_q.assign(log.q.begin(), log.q.end());
        first_current.assign(log.current.begin(), log.current.end());
        first_block = log.q.data();
    }
    const SimulationLog again = sim.run(targets.data(), nullptr, nullptr, n);
    const std::array<const double*, 10> blocks = {again.q.data(),
                                                  again.v.data(),
                                                  again.a.data(),
                                                  again.q_ref.data(),
                                                  again.following_error.data(),
                                                  again.motor_torque.data(),
                                                  again.current.data(),
                                                  again.speed_ref.data(),
                                                  again.motor_speed.data(),
                                                  again.torque_command.data()};
    CHECK(std::find(blocks.begin(), blocks.end(), first_block) != blocks.end(),
          "log storage: the second run did not take the first run's freed block");
    CHECK(std::equal(first_q.begin(), first_q.end(), again.q.begin(), again.q.end()) &&
              std::equal(first_current.begin(), first_current.end(), again.current.begin(), again.current.end()),
          "log storage: the second run's values differ");
}

void test_elastic_simulator() {
    const JointLimits limits = nj130_limits();
    const std::size_t n = 201;  // 0.8 s
    const std::vector<double> targets = ramp(kHoldPose, kHoldPose, n);
    // Holding a pose: the motors at their targets, the links off by the static deflection.
    {
        const DynamicsModel model(nj130_chain(), nj130_links(), kGravity, elastic_nj130_drives(1.0), SpringBalancer{});
        Dynamics dyn(model);
        Simulator sim(dyn, nj130_cascades(), SampleTimes{}, SimulationOptions{}, limits);
        const SimulationLog log = sim.run(targets.data(), nullptr, nullptr, n);
        CHECK(log.error.empty() && log.samples == 6401,
              "elastic hold: " << log.error << ", " << log.samples << " rows");
        CHECK(log.elastic && log.motor_angle.size() == log.samples * kJoints &&
                  log.spring_torque.size() == log.samples * kJoints,
              "elastic hold: the motor-side channels hold every row");
        const SimulationLog stopped = sim.run(targets.data(), nullptr, nullptr, n, [](double) { return false; });
        CHECK(stopped.interrupted && stopped.samples == 0 && stopped.elastic && stopped.motor_angle.empty(),
              "elastic hold stopped at t = 0: " << stopped.samples << " rows, elastic " << stopped.elastic);
        const std::size_t last = (log.samples - 1) * kJoints;
        const Vector6d theta = Eigen::Map<const Vector6d>(log.motor_angle.data() + last);
        const Vector6d q = Eigen::Map<const Vector6d>(log.q.data() + last);
        const Vector6d held = dyn.holding_torque(q);
        for (int j = 0; j < kJoints; ++j) {
            const double c = dyn.drives()[j].elasticity.stiffness;
            CHECK(std::abs(theta[j] - kHoldPose[j]) < 1e-9,
                  "axis " << j + 1 << ": motor off its target by " << theta[j] - kHoldPose[j]);
            CHECK(std::abs((theta[j] - q[j]) - held[j] / c) < 1e-6 * std::abs(held[j] / c) + 1e-12,
                  "axis " << j + 1 << ": deflection " << theta[j] - q[j] << ", holding torque / c " << held[j] / c);
            CHECK(std::abs(log.spring_torque[last + j] - held[j]) < 1e-6 * std::abs(held[j]) + 1e-6,
                  "axis " << j + 1 << ": spring torque " << log.spring_torque[last + j] << ", holding " << held[j]);
        }
    }
    // Too stiff for max_substeps: one message naming the axis.
    {
        auto drives = nj130_drives();
        drives[5].elasticity.stiffness = 1e9;
        const DynamicsModel model(nj130_chain(), nj130_links(), kGravity, drives, SpringBalancer{});
        Dynamics dyn(model);
        Simulator sim(dyn, nj130_cascades(), SampleTimes{}, SimulationOptions{}, limits);
        CHECK_THROWS(sim.run(targets.data(), nullptr, nullptr, n), "axis 6: the elastic joint (stiffness 1e+09 Nm/rad");
    }
    // No link inertia beyond an elastic axis 6 (a point mass on its axis): refused.
    {
        auto links = nj130_links();
        links[5].inertia.setZero();
        links[5].com.setZero();
        auto drives = nj130_drives();
        drives[5].elasticity.stiffness = 1e4;
        const DynamicsModel model(nj130_chain(), links, kGravity, drives, SpringBalancer{});
        Dynamics dyn(model);
        Simulator sim(dyn, nj130_cascades(), SampleTimes{}, SimulationOptions{}, limits);
        CHECK_THROWS(sim.run(targets.data(), nullptr, nullptr, n),
                     "axis 6: the elastic joint has no link-side inertia");
    }
    // The drives' elasticity is checked where the dynamics are built.
    auto drives = nj130_drives();
    drives[2].elasticity.link_feedback = true;
    CHECK_THROWS(DynamicsModel(nj130_chain(), nj130_links(), kGravity, drives, SpringBalancer{}),
                 "drive 3: link feedback needs an elastic joint");
    drives = elastic_nj130_drives(1.0);
    drives[1].rotor_inertia = 0.0;
    CHECK_THROWS(DynamicsModel(nj130_chain(), nj130_links(), kGravity, drives, SpringBalancer{}),
                 "drive 2: an elastic joint needs a rotor inertia > 0");
    drives = elastic_nj130_drives(1.0);
    drives[0].elasticity.backlash = -1e-5;
    CHECK_THROWS(DynamicsModel(nj130_chain(), nj130_links(), kGravity, drives, SpringBalancer{}),
                 "drive 1: stiffness, damping");
}

int main() {
    const Test tests[] = {
        {"forward kinematics", test_forward_kinematics},
        {"jacobian", test_jacobian},
        {"atan2 of the ik", test_atan2_pair},
        {"sincos of the fk", test_sincos_pair},
        {"ik round trips", test_ik_round_trips},
        {"ik singular and unreachable poses", test_ik_singular_poses},
        {"ik track", test_ik_track},
        {"numeric ik", test_numeric_ik},
        {"holding torque", test_holding_torque},
        {"dynamics identities", test_dynamics_identities},
        {"dynamics errors", test_dynamics_errors},
        {"chain dynamics errors", test_chain_dynamics_errors},
        {"simulator holds a pose", test_simulator_holds_a_pose},
        {"simulator moves", test_simulator_moves},
        {"simulator flags", test_simulator_flags},
        {"simulator progress", test_simulator_progress},
        {"simulator divergence", test_simulator_divergence},
        {"simulator errors", test_simulator_errors},
        {"dead zone", test_dead_zone},
        {"log storage", test_log_storage},
        {"elastic simulator", test_elastic_simulator},
    };
    for (const Test& t : tests) {
        g_test = t.name;
        const int before = g_failures;
        std::printf("%s\n", t.name);
        std::fflush(stdout);
        const auto start = std::chrono::steady_clock::now();
        try {
            t.run();
        } catch (const std::exception& e) {
            report_failure(__FILE__, __LINE__, "unexpected exception", e.what());
        }
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::printf("  %s, %.1f s\n", g_failures > before ? "FAILED" : "ok", seconds);
        std::fflush(stdout);
    }
    std::printf("%d checks, %d failed\n", g_checks, g_failures);
    return g_failures == 0 ? 0 : 1;
}
