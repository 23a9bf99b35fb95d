// The C++ core on its own, without Python: the paper's Comau NJ130 (Table 3) with the bundled
// robot file's estimated inertias and drives, its FK at the zero pose (P0), the IK of P0 back,
// the motor holding torques at P0 (the paper's Table 4) and the closed loop of six drive
// cascades on a small joint move.
//
// Built and run by the tests (CMake target example_closed_loop, `make sanitize`); on its own:
//   cmake -S . -B build/examples -DSERVOARM_BUILD_TESTS=ON
//   cmake --build build/examples --target example_closed_loop && build/examples/example_closed_loop
// Exits 1 if an answer is off (IK round trip, Table 4, the move's final following error).
//
// Units: SI, DH joint angles [rad]. The numbers are those of src/servoarm/model/robots/
// comau-nj130.yaml; the controller gains those of `servoarm tune comau-nj130 --json`
// (the `consistent` preset).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "servoarm/dynamics.hpp"
#include "servoarm/ik.hpp"
#include "servoarm/simulator.hpp"

using namespace servoarm;

namespace {

constexpr double kPi = 3.14159265358979323846;

DHChain nj130_chain() {
    const std::array<DHRow, kJoints> rows = {{{0.40, 0.55, -kPi / 2, 0.0},
                                              {0.86, 0.0, 0.0, -kPi / 2},
                                              {0.21, 0.0, -kPi / 2, 0.0},
                                              {0.0, 0.7615773, kPi / 2, 0.0},
                                              {0.0, 0.0, -kPi / 2, 0.0},
                                              {0.0, 0.21, 0.0, 0.0}}};
    Eigen::Isometry3d tool = Eigen::Isometry3d::Identity();  // the TCP: flange turned by 180 deg about z
    tool.linear() = Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    return DHChain(rows, Eigen::Isometry3d::Identity(), tool);
}

std::array<BodyInertia, kJoints> nj130_links() {
    const double mass[kJoints] = {300, 136, 203, 140, 40, 8};
    const Eigen::Vector3d com[kJoints] = {{-0.25, 0.15, 0}, {-0.43, 0.05, 0}, {0, 0, 0},
                                          {0, -0.31158, 0}, {0, 0, 0.1},      {0, 0, -0.02}};
    const Eigen::Vector3d inertia[kJoints] = {{18.3, 24.0, 18.3}, {1.73, 9.4, 9.4},   {8.5, 8.5, 8.5},
                                              {7.55, 1.6, 7.55},  {0.42, 0.42, 0.42}, {0.0217, 0.0217, 0.04}};
    std::array<BodyInertia, kJoints> links;
    for (int i = 0; i < kJoints; ++i) {
        links[i].mass = mass[i];
        links[i].com = com[i];
        links[i].inertia = inertia[i].asDiagonal();
    }
    return links;
}

std::array<Drive, kJoints> nj130_drives() {
    const double gear[kJoints] = {222.9961, 182.916, 179.549, 37.152, 34.4473, 80};
    const double max_speed[kJoints] = {428.1, 351.2, 344.7, 123.2, 114.2, 321.1};
    std::array<Drive, kJoints> drives;
    for (int i = 0; i < kJoints; ++i) {
        const bool big = i < 3;  // axes 1-3 have the larger motors
        Drive& d = drives[i];
        d.gear_ratio = gear[i];
        d.rotor_inertia = big ? 2.0e-3 : 3.0e-4;
        d.torque_constant = big ? 1.23 : 0.6;
        d.max_current = big ? 30 : 20;
        d.max_torque = big ? 36.9 : 12.0;
        d.max_speed = max_speed[i];
        d.friction.viscous = big ? 1.0e-3 : 2.0e-4;
        d.friction.coulomb = big ? 0.3 : 0.1;
    }
    return drives;
}

std::array<AxisCascade, kJoints> consistent_cascades(const std::array<Drive, kJoints>& drives) {
    const double K_P[kJoints] = {6.240002039457874,  15.093115801606716, 4.057262942494793,
                                 1.4339683408745765, 1.0021670668735974, 0.245};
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
    }
    return axes;
}

}  // namespace

int main() {
    bool ok = true;
    const DHChain chain = nj130_chain();
    const JointLimits limits;  // wide open: the example stays near P0

    // FK(0) is the paper's P0 = [1.37158 0 1.62] m; the IK gives the zero joints back.
    const Eigen::Isometry3d p0 = chain.tcp(Vector6d::Zero());
    std::printf("FK(0) = [%.5f %.5f %.5f] m\n", p0.translation().x(), p0.translation().y(), p0.translation().z());
    const AnalyticIK ik(chain, limits);
    IKSolutions solutions;
    ik.solve(p0, Vector6d::Zero(), solutions);
    const Vector6d q0 = solutions.branch[1].q;  // ARM = ELBOW = -1, FLIP = +1: index 1
    std::printf("IK(P0), ARM = ELBOW = -1, FLIP = +1: largest joint %.2e rad\n", q0.cwiseAbs().maxCoeff());
    ok = ok && q0.cwiseAbs().maxCoeff() < 1e-9;

    // One immutable model, and a workspace (Pinocchio's data) for this thread.
    const std::array<Drive, kJoints> drives = nj130_drives();
    const DynamicsModel model(chain, nj130_links(), Eigen::Vector3d(0, 0, -9.81), drives, SpringBalancer{});
    Dynamics workspace(model);
    const Vector6d holding = workspace.motor_torque(Vector6d::Zero(), Vector6d::Zero(), Vector6d::Zero());
    const double table4[kJoints] = {0, -6, -5.741, 0, -1.572, 0};
    std::printf("motor holding torques at P0 [Nm], the paper's Table 4 in brackets:\n");
    for (int j = 0; j < kJoints; ++j) {
        std::printf("  axis %d: %8.3f  (%g)\n", j + 1, holding[j], table4[j]);
        ok = ok && std::abs(holding[j] - table4[j]) < 1e-3;
    }

    // The closed loop: 0.2 s of targets every T_Ax = 4 ms from P0 to a pose nearby, 0.3 s to settle.
    const SampleTimes times;
    SimulationOptions options;
    options.settle_time = 0.3;
    const Vector6d q1 = (Vector6d() << 0.05, 0.05, -0.05, 0.1, 0.1, 0.1).finished();
    const std::size_t n = 51;
    std::vector<double> targets(n * kJoints);
    for (std::size_t k = 0; k < n; ++k)
        for (int j = 0; j < kJoints; ++j) targets[k * kJoints + j] = double(k) / double(n - 1) * q1[j];
    Simulator simulator(workspace, consistent_cascades(drives), times, options, limits);
    const SimulationLog log = simulator.run(targets.data(), nullptr, nullptr, n);
    double largest = 0.0, last = 0.0;
    for (std::size_t c = 0; c < log.samples * kJoints; ++c)
        largest = std::max(largest, std::abs(log.following_error[c]));
    for (int j = 0; j < kJoints; ++j)
        last = std::max(last, std::abs(log.following_error[(log.samples - 1) * kJoints + j]));
    std::printf("closed loop: %zu samples of %g s, largest following error %.3e rad, after settling %.3e rad\n",
                log.samples, times.speed, largest, last);
    ok = ok && log.error.empty() && last < 1e-5;
    std::printf("%s\n", ok ? "ok" : "FAILED");
    return ok ? 0 : 1;
}
