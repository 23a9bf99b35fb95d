// C++ benchmark of the kinematics core: forward kinematics per pose and analytic IK with all
// 8 branches per pose, on random joint vectors inside the limits.
// Usage: bench_kinematics N REPEATS <24 DH values a d alpha theta_offset per row>
//        <16 tool matrix values, row-major> <6 lower limits> <6 upper limits>   (SI units)
// bench/run.py passes the robot it loaded. Prints one JSON object: per measure the per-pose
// times [ns] of each repeat.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "servoarm/ik.hpp"
#include "servoarm/kinematics.hpp"

using namespace servoarm;

int main(int argc, char** argv) {
    constexpr int kValues = 24 + 16 + 12;
    if (argc != 3 + kValues) {
        std::fprintf(stderr, "usage: bench_kinematics N REPEATS <%d robot values> (see bench/run.py)\n", kValues);
        return 2;
    }
    const int n = std::atoi(argv[1]);
    const int repeats = std::atoi(argv[2]);
    std::vector<double> v;
    for (int i = 3; i < argc; ++i) v.push_back(std::atof(argv[i]));
    std::array<DHRow, kJoints> rows;
    for (int i = 0; i < kJoints; ++i) rows[i] = DHRow{v[4 * i], v[4 * i + 1], v[4 * i + 2], v[4 * i + 3]};
    Eigen::Isometry3d tool;
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) tool.matrix()(r, c) = v[24 + 4 * r + c];
    const DHChain chain(rows, Eigen::Isometry3d::Identity(), tool);
    JointLimits limits;
    for (int j = 0; j < kJoints; ++j) {
        limits.lower[j] = v[40 + j];
        limits.upper[j] = v[46 + j];
    }
    const AnalyticIK ik(chain, limits);

    std::mt19937_64 rng(42);
    std::vector<Vector6d> q(n);
    std::vector<Eigen::Isometry3d> poses(n);
    for (int k = 0; k < n; ++k) {
        for (int j = 0; j < kJoints; ++j)
            q[k][j] = std::uniform_real_distribution<double>(limits.lower[j], limits.upper[j])(rng);
        poses[k] = chain.tcp(q[k]);
    }

    double sink = 0.0;  // keeps the optimiser from dropping the work
    auto time_per_pose = [&](auto&& body) {
        std::vector<double> ns;
        for (int r = 0; r < repeats; ++r) {
            const auto t0 = std::chrono::steady_clock::now();
            for (int k = 0; k < n; ++k) body(k);
            const auto t1 = std::chrono::steady_clock::now();
            ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / n);
        }
        return ns;
    };
    const auto fk_ns = time_per_pose([&](int k) { sink += chain.tcp(q[k]).translation().x(); });
    IKSolutions sols;
    const Vector6d reference = Vector6d::Zero();
    const auto ik_ns = time_per_pose([&](int k) {
        ik.solve(poses[k], reference, sols);
        sink += sols.branch[7].q[5];
    });

    auto print = [](const char* name, const std::vector<double>& v, bool last) {
        std::printf("\"%s\": [", name);
        for (std::size_t i = 0; i < v.size(); ++i) std::printf("%s%.2f", i ? ", " : "", v[i]);
        std::printf("]%s", last ? "" : ", ");
    };
    std::printf("{\"poses\": %d, ", n);
    print("fk_ns", fk_ns, false);
    print("ik8_ns", ik_ns, false);
    std::printf("\"sink\": %g}\n", sink);
    return 0;
}
