// C++ benchmark of the kinematics core on the comau-nj130 chain (paper Table 3):
// forward kinematics per pose and analytic IK with all 8 branches per pose.
// Prints one JSON object: per measure the per-pose times [ns] of each repeat.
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
    const int n = argc > 1 ? std::atoi(argv[1]) : 100000;
    const int repeats = argc > 2 ? std::atoi(argv[2]) : 15;
    const double h = M_PI / 2;
    const std::array<DHRow, kJoints> rows{{{0.40, 0.55, -h, 0}, {0.86, 0, 0, -h}, {0.21, 0, -h, 0},
                                           {0, 0.7615773, h, 0}, {0, 0, -h, 0}, {0, 0.21, 0, 0}}};
    Eigen::Isometry3d tool = Eigen::Isometry3d::Identity();
    tool.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const DHChain chain(rows, Eigen::Isometry3d::Identity(), tool);
    JointLimits limits;
    limits.lower << -M_PI, -1.047, -1.301, -3.49, -2.094, -12.566;
    limits.upper << M_PI, 2.181, 1.309, 3.49, 2.094, 12.566;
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
