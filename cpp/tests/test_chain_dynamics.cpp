// The chain dynamics (chain_dynamics.hpp) against Pinocchio's ABA, its oracle: on random chains
// of six revolute z joints (random placements, physically valid bodies from 10 g to 300 kg, a
// payload merged into the last body on half of them, armature on some joints and zero on the
// others, as on the elastic axes, random gravity), at random states, the joint accelerations
// agree with pinocchio::aba to 1e-12 of their largest magnitude; a model that is not such a
// chain is refused. Its own translation unit: it includes Pinocchio's algorithms (slow to
// compile), test_core.cpp does not.
//
// Build: cmake -DSERVOARM_BUILD_TESTS=ON (ctest runs it; `make sanitize` under ASan and UBSan).
// Exit code 0 if every check passes.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>

#include "../src/pinocchio_chain.hpp"

using namespace servoarm;

namespace {

constexpr double kTolerance = 1e-12;  // relative to the largest joint acceleration

std::mt19937_64 rng(14);

double uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }

Eigen::Vector3d random_vector(double half_width) {
    return Eigen::Vector3d(uniform(-half_width, half_width), uniform(-half_width, half_width),
                           uniform(-half_width, half_width));
}

Eigen::Matrix3d random_rotation() {
    Eigen::Quaterniond r(uniform(-1, 1), uniform(-1, 1), uniform(-1, 1), uniform(-1, 1));
    return r.normalized().toRotationMatrix();
}

/// A physically valid body: mass log-uniform in [0.01, 300] kg, the centre of mass within
/// 0.5 m, principal moments from positive second moments (so each is at most the sum of the
/// other two), turned at random.
pinocchio::Inertia random_body() {
    const double mass = std::exp(uniform(std::log(0.01), std::log(300.0)));
    const Eigen::Vector3d second = mass * Eigen::Vector3d(uniform(1e-4, 0.1), uniform(1e-4, 0.1), uniform(1e-4, 0.1));
    const Eigen::Vector3d principal(second.y() + second.z(), second.x() + second.z(), second.x() + second.y());
    const Eigen::Matrix3d turn = random_rotation();
    const Eigen::Matrix3d inertia = turn * principal.asDiagonal() * turn.transpose();
    return pinocchio::Inertia(mass, random_vector(0.5), pinocchio::Symmetric3(inertia));
}

/// Six revolute z joints in series, or with joint 4 about x (`x_joint`).
pinocchio::Model random_chain(bool payload, bool x_joint = false) {
    pinocchio::Model model;
    pinocchio::JointIndex parent = 0;
    for (int i = 0; i < kJoints; ++i) {
        const pinocchio::SE3 placement(random_rotation(), random_vector(1.0));
        const std::string name = "joint_" + std::to_string(i + 1);
        parent = x_joint && i == 3 ? model.addJoint(parent, pinocchio::JointModelRX(), placement, name)
                                   : model.addJoint(parent, pinocchio::JointModelRZ(), placement, name);
        model.appendBodyToJoint(parent, random_body(), pinocchio::SE3::Identity());
    }
    if (payload) model.appendBodyToJoint(parent, random_body(), pinocchio::SE3(random_rotation(), random_vector(0.3)));
    for (int i = 0; i < kJoints; ++i)  // a third of the joints without armature (elastic axes)
        model.armature[i] = uniform(0, 3) < 1 ? 0.0 : std::exp(uniform(std::log(1e-3), std::log(50.0)));
    model.gravity.linear(9.81 * random_vector(1.0).normalized());
    return model;
}

}  // namespace

int main() {
    int checks = 0, failures = 0;
    double worst = 0.0;
    for (int m = 0; m < 200; ++m) {
        const pinocchio::Model model = random_chain(m % 2 == 1);
        pinocchio::Data data(model);
        const ChainDynamics chain = chain_dynamics_of(model);
        for (int k = 0; k < 50; ++k) {
            Vector6d q, v, tau;
            for (int j = 0; j < kJoints; ++j) {
                q[j] = uniform(-M_PI, M_PI);
                v[j] = uniform(-3.0, 3.0);
                tau[j] = uniform(-500.0, 500.0);
            }
            const Vector6d expected = pinocchio::aba(model, data, q, v, tau);
            const Vector6d a = chain.forward_dynamics(q, v, tau);
            const double error = (a - expected).cwiseAbs().maxCoeff() / expected.cwiseAbs().maxCoeff();
            worst = std::max(worst, error);
            ++checks;
            if (!(error <= kTolerance) && ++failures <= 10) {
                std::fprintf(stderr, "chain %d, state %d: relative difference to pinocchio::aba %.3e\n", m, k, error);
            }
        }
    }
    // A model of another kind is refused.
    ++checks;
    try {
        chain_dynamics_of(random_chain(false, true));
        ++failures;
        std::fprintf(stderr, "a chain with a revolute x joint was not refused\n");
    } catch (const std::invalid_argument& e) {
        if (std::string(e.what()).find("not a chain of six revolute z joints") == std::string::npos) {
            ++failures;
            std::fprintf(stderr, "unexpected message: %s\n", e.what());
        }
    }
    std::printf(
        "chain dynamics against pinocchio::aba: %d checks, %d failures; worst relative difference %.2e "
        "(tolerance %.0e)\n",
        checks, failures, worst, kTolerance);
    return failures == 0 ? 0 : 1;
}
