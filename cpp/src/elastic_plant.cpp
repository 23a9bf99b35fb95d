#include "servoarm/elastic_plant.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace servoarm {

PlantRates plant_rates(Dynamics& dynamics, const PlantState& s, const Vector6d& tau_motor, const Vector6d* wrench) {
    const auto& drives = dynamics.drives();
    Vector6d tau = wrench ? Vector6d(dynamics.model().chain().jacobian(s.q).transpose() * *wrench) : Vector6d::Zero();
    PlantRates r;
    for (int j = 0; j < kJoints; ++j) {
        const Drive& d = drives[j];
        const double g = d.gear_ratio;
        const double friction = g * d.friction.torque(g * s.omega[j]);  // joint side, at the motor's speed
        if (!d.elasticity.elastic()) {
            tau[j] += g * tau_motor[j] - friction;
            continue;
        }
        const double spring = d.elasticity.torque(s.theta[j] - s.q[j], s.omega[j] - s.v[j]);
        const bool on_link = d.elasticity.link_friction;
        tau[j] += spring - (on_link ? g * d.friction.torque(g * s.v[j]) : 0.0);
        r.alpha[j] = (g * tau_motor[j] - spring - (on_link ? 0.0 : friction)) / (g * g * d.rotor_inertia);
    }
    r.a = dynamics.forward_dynamics_elastic(s.q, s.v, tau);
    for (int j = 0; j < kJoints; ++j)
        if (!drives[j].elasticity.elastic()) r.alpha[j] = r.a[j];
    return r;
}

namespace {

/// d f / d w [Nm s/rad] of the friction law (GearFriction::torque) at motor speed w [rad/s].
double friction_slope(const GearFriction& f, double w) {
    const double x = w / f.smoothing_speed, y = w / f.second_smoothing_speed, z = w / f.stribeck_speed;
    const double stribeck = f.stribeck * std::exp(-z * z);
    const double t = std::tanh(x), u = std::tanh(y);
    return f.viscous - 2.0 * z / f.stribeck_speed * stribeck * t +
           (f.coulomb + stribeck) * (1.0 - t * t) / f.smoothing_speed +
           f.second_coulomb * (1.0 - u * u) / f.second_smoothing_speed;
}

}  // namespace

Vector6d plant_euler_step(Dynamics& dynamics, PlantState& s, double h, const Vector6d& tau_motor,
                          const Vector6d* wrench) {
    PlantRates r = plant_rates(dynamics, s, tau_motor, wrench);
    const auto& drives = dynamics.drives();
    // The gear friction of an elastic axis meets the rotor alone, or the link alone, and its
    // slope at standstill can be far too steep for an explicit step there: linearly implicit in
    // the friction, the rotor's speed step is h alpha / (1 + h f'(G omega) / J_rotor), and the
    // links' is h (M + h D)^-1 M a with D = diag(G^2 f'(G v)) on the link-side frictions.
    Vector6d link_slope = Vector6d::Zero();
    for (int j = 0; j < kJoints; ++j) {
        const Drive& d = drives[j];
        if (!d.elasticity.elastic()) continue;
        const double g = d.gear_ratio;
        if (d.elasticity.link_friction) {
            link_slope[j] = g * g * std::max(friction_slope(d.friction, g * s.v[j]), 0.0);
        } else {
            const double slope = std::max(friction_slope(d.friction, g * s.omega[j]), 0.0);
            r.alpha[j] /= 1.0 + h * slope / d.rotor_inertia;
        }
    }
    if (link_slope.any()) {
        const Matrix6d mass = dynamics.mass_matrix_elastic(s.q);
        Matrix6d damped = mass;
        damped.diagonal() += h * link_slope;
        r.a = damped.ldlt().solve(mass * r.a);
    }
    s.v += h * r.a;
    s.q += h * s.v;
    s.omega += h * r.alpha;
    s.theta += h * s.omega;
    return r.a;
}

namespace {

/// The state `base` advanced by dt [s] along the speeds of `along` and the accelerations r.
PlantState advanced(const PlantState& base, const PlantState& along, const PlantRates& r, double dt) {
    PlantState s;
    s.q = base.q + dt * along.v;
    s.v = base.v + dt * r.a;
    s.theta = base.theta + dt * along.omega;
    s.omega = base.omega + dt * r.alpha;
    return s;
}

}  // namespace

Vector6d plant_rk4_step(Dynamics& dynamics, PlantState& s, double h, const Vector6d& tau_start,
                        const Vector6d& tau_middle, const Vector6d& tau_end, const Vector6d* wrench) {
    const PlantRates r1 = plant_rates(dynamics, s, tau_start, wrench);
    const PlantState s2 = advanced(s, s, r1, 0.5 * h);
    const PlantRates r2 = plant_rates(dynamics, s2, tau_middle, wrench);
    const PlantState s3 = advanced(s, s2, r2, 0.5 * h);
    const PlantRates r3 = plant_rates(dynamics, s3, tau_middle, wrench);
    const PlantState s4 = advanced(s, s3, r3, h);
    const PlantRates r4 = plant_rates(dynamics, s4, tau_end, wrench);
    s.q += h / 6.0 * (s.v + 2.0 * s2.v + 2.0 * s3.v + s4.v);
    s.theta += h / 6.0 * (s.omega + 2.0 * s2.omega + 2.0 * s3.omega + s4.omega);
    s.v += h / 6.0 * (r1.a + 2.0 * r2.a + 2.0 * r3.a + r4.a);
    s.omega += h / 6.0 * (r1.alpha + 2.0 * r2.alpha + 2.0 * r3.alpha + r4.alpha);
    return r1.a;
}

Vector6d spring_torques(const std::array<Drive, kJoints>& drives, const PlantState& s) {
    Vector6d tau = Vector6d::Zero();
    for (int j = 0; j < kJoints; ++j)
        if (drives[j].elasticity.elastic())
            tau[j] = drives[j].elasticity.torque(s.theta[j] - s.q[j], s.omega[j] - s.v[j]);
    return tau;
}

void couple_rigid_axes(const std::array<Drive, kJoints>& drives, PlantState& s) {
    for (int j = 0; j < kJoints; ++j)
        if (!drives[j].elasticity.elastic()) {
            s.theta[j] = s.q[j];
            s.omega[j] = s.v[j];
        }
}

StiffestJoint stiffest_joint(Dynamics& dynamics, const Vector6d& q, bool explicit_friction) {
    const auto& drives = dynamics.drives();
    const Matrix6d link = dynamics.mass_matrix_elastic(q);
    // Coordinates: the six link angles, then the motor angle of each elastic axis.
    int n = kJoints;
    for (const Drive& d : drives) n += d.elasticity.elastic() ? 1 : 0;
    Eigen::MatrixXd mass = Eigen::MatrixXd::Zero(n, n), stiffness = Eigen::MatrixXd::Zero(n, n);
    mass.topLeftCorner(kJoints, kJoints) = link;
    const Eigen::LDLT<Matrix6d> ldlt(link);
    const Matrix6d inverse = ldlt.solve(Matrix6d::Identity());
    StiffestJoint out;
    for (int j = 0, m = kJoints; j < kJoints; ++j) {
        const Drive& d = drives[j];
        const JointElasticity& e = d.elasticity;
        if (!e.elastic()) continue;
        const double motor = d.gear_ratio * d.gear_ratio * d.rotor_inertia;
        // The linearised spring is c at most (the dead zone's slope is below 1).
        mass(m, m) = motor;
        stiffness(j, j) += e.stiffness;
        stiffness(m, m) += e.stiffness;
        stiffness(j, m) = stiffness(m, j) = -e.stiffness;
        ++m;
        const double link_inertia = 1.0 / inverse(j, j);
        if (ldlt.info() != Eigen::Success || !(inverse(j, j) > 0.0) || !std::isfinite(inverse(j, j)) ||
            !(link_inertia > 1e-12 * link.diagonal().cwiseAbs().maxCoeff())) {
            std::ostringstream msg;
            msg << "axis " << j + 1 << ": the elastic joint has no link-side inertia at q = [" << q.transpose()
                << "] rad (the link-side mass matrix is singular), so no step can integrate its spring; "
                   "give the links beyond it (the flange, the payload) an inertia, or make the joint rigid";
            throw std::invalid_argument(msg.str());
        }
        const double per_mass = 1.0 / link_inertia + 1.0 / motor;
        const double frequency = std::sqrt(e.stiffness * per_mass);
        out.rate = std::max(out.rate, e.damping * per_mass);
        if (explicit_friction && e.link_friction)  // the friction's own decay rate on the link
            out.rate = std::max(out.rate, d.gear_ratio * d.gear_ratio * d.friction.max_slope() / link_inertia);
        if (frequency > out.axis_frequency) {
            out.axis = j;
            out.axis_frequency = frequency;
            out.link_inertia = link_inertia;
            out.motor_inertia = motor;
        }
    }
    if (out.axis < 0) return out;
    const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> modes(stiffness, mass, Eigen::EigenvaluesOnly);
    const double highest = modes.info() == Eigen::Success ? modes.eigenvalues().maxCoeff() : INFINITY;
    out.rate = std::max(out.rate, std::sqrt(std::max(highest, 0.0)));
    return out;
}

double step_rate_limit(bool rk4) { return rk4 ? 0.3 : 0.15; }

PlantState rest_state(const std::array<Drive, kJoints>& drives, const Vector6d& q_target, const Vector6d& held,
                      const Vector6d* deflection) {
    PlantState s;
    s.q = s.theta = q_target;
    for (int j = 0; j < kJoints; ++j) {
        const JointElasticity& e = drives[j].elasticity;
        if (!e.elastic()) continue;
        const double x = deflection ? (*deflection)[j] : e.dead_zone_inverse(held[j] / e.stiffness);
        if (e.link_feedback)
            s.theta[j] = q_target[j] + x;
        else
            s.q[j] = q_target[j] - x;
    }
    return s;
}

}  // namespace servoarm
