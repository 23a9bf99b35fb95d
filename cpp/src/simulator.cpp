#include "servoarm/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace servoarm {
namespace {

int whole_ratio(double slow, double fast, const char* what) {
    const double r = slow / fast;
    const double k = std::nearbyint(r);
    // Negated so that NaN fails too (and an infinite or huge ratio, which no int holds).
    if (!(fast > 0.0) || !(k >= 1.0 && k <= double(std::numeric_limits<int>::max())) || !(std::abs(r - k) <= 1e-9 * k))
        throw std::invalid_argument(std::string(what) + " must be a whole multiple of the faster sample time");
    return static_cast<int>(k);
}

/// A whole number as text, also one beyond the range of int (or inf).
std::string whole_number(double x) {
    std::ostringstream s;
    s.precision(17);
    s << x;
    return s.str();
}

/// A number as text with 6 significant digits (1.2e-12, not 0.000000).
std::string number(double x) {
    std::ostringstream s;
    s << x;
    return s.str();
}

/// Exact current over a step h under a held input: value at time s within the step; decay is
/// exp(-h / tau), the same for every step of a run (computed once, see ClosedLoop::decay).
struct CurrentRelaxation {
    double start, end, tau, decay;
    double at(double s) const { return end + (start - end) * std::exp(-s / tau); }
    double at_end() const { return end + (start - end) * decay; }
    double mean(double h) const { return end + (start - end) * tau / h * (1.0 - decay); }
};

/// The joint targets (n, 6) at T_Ax and, optionally (null), their speeds and accelerations.
struct JointTargets {
    const double *q, *v, *a;
    std::size_t n;

    static double sample(const double* series, std::size_t k, int j) { return series[k * kJoints + j]; }
    /// A series at time s (in samples of T_Ax), linear between samples, held at the ends.
    double at(const double* series, double s, int j) const {
        s = std::max(s, 0.0);
        const std::size_t lo = std::min(std::size_t(s), n - 1), hi = std::min(lo + 1, n - 1);
        const double w = std::min(s - double(lo), 1.0);
        return (1.0 - w) * sample(series, lo, j) + w * sample(series, hi, j);
    }
};

/// The speed controllers' torque commands [Nm, motor side] and whether each was limited.
struct TorqueCommand {
    Vector6d torque = Vector6d::Zero();
    std::array<bool, kJoints> limited{};
};

/// One run of the closed loop: the controllers' states and the plant's, stepped by
/// Simulator::run. The steps, in the order run() calls them at a sample instant: the position
/// step (every T_Ax), the speed step (every T_An), the current step (every T_Ai), then the
/// integration of the plant over T_Ai.
class ClosedLoop {
public:
    /// `substeps` per T_Ai; with elastic joints or a wrench (`inputs`) the plant is integrated
    /// as link and motor sides (elastic_plant.hpp), else as before with one ABA of all rotors.
    ClosedLoop(Dynamics& dyn, std::array<AxisCascade, kJoints>& axes, const SampleTimes& times,
               const SimulationOptions& opt, const JointLimits& limits, const JointTargets& targets,
               const ProcessInputs& inputs, int substeps)
        : dyn_(dyn),
          drives_(dyn.drives()),
          axes_(axes),
          times_(times),
          opt_(opt),
          limits_(limits),
          targets_(targets),
          inputs_(inputs),
          substeps_(substeps),
          h_(times.current / substeps),
          feedforward_(opt.torque_feedforward > 0.0 && targets.v != nullptr && targets.a != nullptr),
          elastic_(dyn.any_elastic()),
          coupled_(elastic_ || inputs.wrench != nullptr) {
        plant_.q = plant_.theta = Eigen::Map<const Vector6d>(targets.q);
        if (coupled_) start_at_rest();
        // Start at rest, the controllers holding the robot (or from zero torque): the motors hold
        // no more than their limits (the robot then sags).
        TorqueCommand hold;
        if (opt_.start_from_holding) hold.torque = dyn_.motor_torque(q_, v_, v_);
        if (opt_.start_from_holding && inputs_.wrench) {  // the motors hold the wrench too
            const Vector6d carried = dyn_.model().chain().jacobian(q_).transpose() * *wrench_at(0.0);
            for (int j = 0; j < kJoints; ++j) hold.torque[j] -= carried[j] / drives_[j].gear_ratio;
        }
        for (int j = 0; j < kJoints; ++j) {
            const double limit = axes_[j].speed.torque_limit;
            hold.limited[j] = limit > 0.0 && std::fabs(hold.torque[j]) > limit;
            if (hold.limited[j]) hold.torque[j] = std::copysign(limit, hold.torque[j]);
        }
        torque_.reset(hold);
        speed_setpoint_.reset(Vector6d::Zero());
        torque_feedforward_.reset(Vector6d::Zero());
        Vector6d voltage;
        for (int j = 0; j < kJoints; ++j) {
            AxisCascade& ax = axes_[j];
            ax.speed.reset(0.0, hold.torque[j]);
            current_[j] = hold.torque[j] / ax.current.K_m;
            ax.current.error = 0.0;
            ax.current.voltage = ax.current.R * current_[j];
            voltage[j] = ax.current.voltage;
            theta_prev_[j] = drives_[j].gear_ratio * plant_.theta[j];
        }
        voltage_.reset(voltage);
    }

    /// The motor speeds from the motor encoder's angle difference over T_An (0 at the first sample).
    void measure_speed(bool first) {
        for (int j = 0; j < kJoints; ++j) {
            const double theta = drives_[j].gear_ratio * plant_.theta[j];
            motor_speed_[j] = first ? 0.0 : (theta - theta_prev_[j]) / times_.speed;
            theta_prev_[j] = theta;
        }
    }

    /// Every T_Ax, at target `index`: the position controllers' speed setpoints and the torque
    /// feedforward of one T_Ax ago take effect; the new ones are computed.
    void position_step(std::size_t index) {
        speed_from_ = speed_setpoint_.active;
        const double speed_lead = opt_.speed_feedforward_lead / times_.position;  // in samples of T_Ax
        Vector6d setpoint;
        for (int j = 0; j < kJoints; ++j) {
            const double g = drives_[j].gear_ratio;
            const double v_ref = targets_.v ? g * targets_.at(targets_.v, double(index) + speed_lead, j) : 0.0;
            const double measured = drives_[j].elasticity.link_feedback ? q_[j] : plant_.theta[j];  // its encoder
            setpoint[j] = axes_[j].position.update(g * JointTargets::sample(targets_.q, index, j), g * measured, v_ref);
        }
        speed_setpoint_.advance(setpoint);
        torque_feedforward_.advance(feedforward_ ? model_torque_feedforward(index) : Vector6d::Zero());
    }

    /// The speed setpoint at `fraction` (0..1) of the way through the current T_Ax: held, or
    /// interpolated from the setpoint before.
    Vector6d speed_setpoint(double fraction) const {
        const Vector6d& active = speed_setpoint_.active;
        return opt_.fine_interpolation ? speed_from_ + fraction * (active - speed_from_) : active;
    }

    /// Every T_An, at `now` (in samples of T_Ax): the torque commands of one T_An ago take effect;
    /// the speed controllers compute the new ones from `speed_ref` and the measured motor speeds.
    void speed_step(const Vector6d& speed_ref, double now) {
        TorqueCommand next;
        for (int j = 0; j < kJoints; ++j) {
            const double* extra = inputs_.motor_torque_feedforward;
            const double ff =
                extra ? torque_feedforward_.active[j] + targets_.at(extra, now, j) : torque_feedforward_.active[j];
            next.torque[j] = axes_[j].speed.update(speed_ref[j], motor_speed_[j], ff);
            next.limited[j] = axes_[j].speed.saturated;
        }
        torque_.advance(next);
    }

    /// Every T_Ai: the explicit current controllers' voltages of one T_Ai ago take effect; the new
    /// ones follow from the torque commands in effect and the currents.
    void current_step() {
        Vector6d voltage = voltage_.pending;
        for (int j = 0; j < kJoints; ++j) {
            CurrentLoop& cl = axes_[j].current;
            if (cl.model == CurrentLoop::kExplicit)
                voltage[j] = cl.update(torque_.active.torque[j] / cl.K_m, current_[j]);
        }
        voltage_.advance(voltage);
    }

    /// The plant over one T_Ai from `now` (in samples of T_Ax) in substeps: the currents exactly
    /// under the held inputs, the mechanics by semi-implicit Euler or RK4.
    void integrate(double now) {
        const double h = h_;
        for (int sub = 0; sub < substeps_; ++sub) {
            std::array<CurrentRelaxation, kJoints> relax;
            for (int j = 0; j < kJoints; ++j) {
                double end;
                const double motor_speed = drives_[j].gear_ratio * plant_.omega[j];  // for the back-EMF
                const double tau = axes_[j].current.relaxation(current_input(j), motor_speed, end);
                relax[j] = CurrentRelaxation{current_[j], end, tau, decay(j, tau)};
            }
            auto torque_at = [&](double s) {
                Vector6d t;
                for (int j = 0; j < kJoints; ++j) t[j] = axes_[j].current.K_m * relax[j].at(s);
                return t;
            };
            const Vector6d* w =
                coupled_ ? wrench_at(now + (double(sub) / substeps_) * times_.current / times_.position) : nullptr;
            if (opt_.integrator == SimulationOptions::kEuler) {
                Vector6d torque;
                for (int j = 0; j < kJoints; ++j) torque[j] = axes_[j].current.K_m * relax[j].mean(h);
                if (coupled_) {
                    acc_ = plant_euler_step(dyn_, plant_, h, torque, w);
                } else {
                    acc_ = dyn_.forward_dynamics_motor(q_, v_, torque);
                    v_ += h * acc_;
                    q_ += h * v_;
                }
            } else if (coupled_) {
                acc_ = plant_rk4_step(dyn_, plant_, h, torque_at(0.0), torque_at(0.5 * h), torque_at(h), w);
            } else {
                const Vector6d t0 = torque_at(0.0), t_half = torque_at(0.5 * h), t1 = torque_at(h);
                const Vector6d a1 = dyn_.forward_dynamics_motor(q_, v_, t0);
                const Vector6d v2 = v_ + 0.5 * h * a1;
                const Vector6d a2 = dyn_.forward_dynamics_motor(q_ + 0.5 * h * v_, v2, t_half);
                const Vector6d v3 = v_ + 0.5 * h * a2;
                const Vector6d a3 = dyn_.forward_dynamics_motor(q_ + 0.5 * h * v2, v3, t_half);
                const Vector6d v4 = v_ + h * a3;
                const Vector6d a4 = dyn_.forward_dynamics_motor(q_ + h * v3, v4, t1);
                q_ += h / 6.0 * (v_ + 2.0 * v2 + 2.0 * v3 + v4);
                v_ += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
                acc_ = a1;
            }
            for (int j = 0; j < kJoints; ++j) current_[j] = relax[j].at_end();
            couple_rigid_axes(drives_, plant_);
        }
    }

    /// Row `row` of the log at time t [s], which is `now` samples of T_Ax, with the speed
    /// setpoint in effect.
    void log_row(SimulationLog& log, std::size_t row, double t, double now, const Vector6d& speed_ref) const {
        log.t[row] = t;
        const Vector6d spring = elastic_ ? spring_torques(drives_, plant_) : Vector6d::Zero();
        for (int j = 0; j < kJoints; ++j) {
            const std::size_t c = row * kJoints + j;
            const double q_ref = targets_.at(targets_.q, now, j);  // the target at this instant
            log.q[c] = q_[j];
            log.v[c] = v_[j];
            log.a[c] = acc_[j];
            log.q_ref[c] = q_ref;
            log.following_error[c] = q_ref - q_[j];
            log.current[c] = current_[j];
            log.motor_torque[c] = axes_[j].current.K_m * current_[j];
            log.speed_ref[c] = speed_ref[j];
            log.motor_speed[c] = motor_speed_[j];
            log.torque_command[c] = torque_.active.torque[j];
            if (elastic_) {
                log.motor_angle[c] = plant_.theta[j];
                log.motor_velocity[c] = plant_.omega[j];
                log.spring_torque[c] = spring[j];
            }
            const bool outside = q_[j] < limits_.lower[j] || q_[j] > limits_.upper[j];
            log.saturation[c] = (torque_.active.limited[j] ? kTorqueLimit : 0) |
                                (axes_[j].current.saturated ? kVoltageLimit : 0) |
                                (axes_[j].position.saturated ? kSpeedLimit : 0) | (outside ? kJointLimit : 0);
        }
    }

    /// Empty while the state is physical, else why not (at time t [s]).
    std::string divergence(double t) const {
        for (int j = 0; j < kJoints; ++j) {
            if (!std::isfinite(q_[j]) || !std::isfinite(v_[j]) || std::abs(v_[j]) > 1e4 ||
                !std::isfinite(plant_.theta[j]) || !(std::abs(plant_.omega[j]) <= 1e4)) {
                std::ostringstream msg;
                msg << "the simulation diverged at t = " << t << " s on axis " << j + 1 << " (q = " << q_[j]
                    << " rad, v = " << v_[j] << " rad/s)";
                return msg.str();
            }
        }
        return {};
    }

private:
    /// The wrench at the TCP [N, Nm] at time `at` (in samples of T_Ax), or null without one.
    const Vector6d* wrench_at(double at) {
        if (!inputs_.wrench) return nullptr;
        for (int j = 0; j < kJoints; ++j) wrench_[j] = targets_.at(inputs_.wrench, at, j);
        return &wrench_;
    }

    /// At rest at the first target: the springs carry the holding torques (less what the wrench
    /// takes) at the deflected link angles (two passes), or the preset deflection, or nothing.
    void start_at_rest() {
        const Vector6d first = plant_.q, preset = Eigen::Map<const Vector6d>(opt_.initial_deflection.data());
        const Vector6d* w = wrench_at(0.0);
        plant_ = rest_state(drives_, first, Vector6d::Zero(), opt_.preset_deflection ? &preset : nullptr);
        for (int pass = 0; pass < 2 && opt_.start_from_holding && !opt_.preset_deflection; ++pass) {
            Vector6d held = dyn_.holding_torque(plant_.q);
            if (w) held -= dyn_.model().chain().jacobian(plant_.q).transpose() * *w;
            plant_ = rest_state(drives_, first, held, nullptr);
        }
    }

    /// The dynamic part of the model's motor torque for the targets ahead of `index` by the
    /// torque feedforward's lead: the speed controller's integral holds the robot against gravity.
    Vector6d model_torque_feedforward(std::size_t index) {
        Vector6d q_ff, v_ff, a_ff;
        const double ahead = double(index) + opt_.torque_feedforward_lead / times_.position;
        for (int j = 0; j < kJoints; ++j) {
            q_ff[j] = targets_.at(targets_.q, ahead, j);
            v_ff[j] = targets_.at(targets_.v, ahead, j);
            a_ff[j] = targets_.at(targets_.a, ahead, j);
        }
        return opt_.torque_feedforward *
               (dyn_.motor_torque(q_ff, v_ff, a_ff) - dyn_.motor_torque(q_ff, Vector6d::Zero(), Vector6d::Zero()));
    }

    /// exp(-h / tau) of axis j's current relaxation over a substep h, computed again only when
    /// tau changes (the drive fixes it: an exp per axis and step saved).
    double decay(int j, double tau) {
        if (tau != decay_tau_[j]) {
            decay_tau_[j] = tau;
            decay_[j] = std::exp(-h_ / tau);
        }
        return decay_[j];
    }

    /// What the current loop of axis j holds over the step: the current setpoint (equivalent
    /// loop) or the voltage (explicit).
    double current_input(int j) const {
        const CurrentLoop& cl = axes_[j].current;
        return cl.model == CurrentLoop::kEquivalent ? torque_.active.torque[j] / cl.K_m : voltage_.active[j];
    }

    Dynamics& dyn_;
    const std::array<Drive, kJoints>& drives_;
    std::array<AxisCascade, kJoints>& axes_;
    const SampleTimes& times_;
    const SimulationOptions& opt_;
    const JointLimits& limits_;
    const JointTargets targets_;
    const ProcessInputs inputs_;
    const int substeps_;
    const double h_;  // the substep [s]
    const bool feedforward_, elastic_, coupled_;

    // The plant: link and motor sides (q_ and v_ name the link's), the last step's link
    // accelerations; motor currents; the wrench of the step.
    PlantState plant_;
    Vector6d& q_ = plant_.q;
    Vector6d& v_ = plant_.v;
    Vector6d acc_ = Vector6d::Zero(), current_, wrench_;
    // The encoder: the last motor angles and the speeds measured from them.
    Vector6d theta_prev_, motor_speed_ = Vector6d::Zero();
    // The controllers' outputs through their dead times; speed_from_ is the setpoint in effect
    // over the T_Ax before (the start of the fine interpolation).
    DeadTime<Vector6d> speed_setpoint_, torque_feedforward_, voltage_;
    Vector6d speed_from_ = Vector6d::Zero();
    DeadTime<TorqueCommand> torque_;
    std::array<double, kJoints> decay_tau_{}, decay_{};
};

/// The log's per-axis channels of doubles that every run fills.
std::array<LogChannel<double>*, 10> rigid_channels(SimulationLog& log) {
    return {&log.q,       &log.v,         &log.a,           &log.q_ref,         &log.following_error, &log.motor_torque,
            &log.current, &log.speed_ref, &log.motor_speed, &log.torque_command};
}

/// Those only runs with elastic joints fill (empty otherwise).
std::array<LogChannel<double>*, 3> elastic_channels(SimulationLog& log) {
    return {&log.motor_angle, &log.motor_velocity, &log.spring_torque};
}

/// Every channel the run fills (the elastic ones if log.elastic) sized to `rows` rows: before the
/// run its room (not yet written), after it the rows written (the log's allocator neither writes
/// nor moves on the way).
void size_channels(SimulationLog& log, std::size_t rows) {
    for (LogChannel<double>* channel : rigid_channels(log)) channel->resize(rows * kJoints);
    if (log.elastic)
        for (LogChannel<double>* channel : elastic_channels(log)) channel->resize(rows * kJoints);
    log.t.resize(rows);
    log.saturation.resize(rows * kJoints);
}

/// The log cut to the `rows` rows written.
void cut_to(SimulationLog& log, std::size_t rows) {
    log.samples = rows;
    size_channels(log, rows);
}

}  // namespace

Simulator::Simulator(Dynamics& dynamics, const std::array<AxisCascade, kJoints>& axes, const SampleTimes& times,
                     const SimulationOptions& options, const JointLimits& limits)
    : dyn_(dynamics), axes_(axes), times_(times), opt_(options), limits_(limits) {
    current_per_speed_ = whole_ratio(times_.speed, times_.current, "the speed sample time");
    speed_per_position_ = whole_ratio(times_.position, times_.speed, "the position sample time");
    if (opt_.substeps < 1 || opt_.log_every < 1) throw std::invalid_argument("substeps and log_every must be >= 1");
    if (opt_.max_substeps < opt_.substeps) throw std::invalid_argument("max_substeps must be >= substeps");
    if (!(opt_.settle_time >= 0.0)) throw std::invalid_argument("settle_time must be >= 0");
    if (!(opt_.settle_time / times_.current < 0x1p53))  // run() counts its steps in an integer
        throw std::invalid_argument("settle_time must be finite and shorter than 2^53 steps of T_Ai");
    if (!(opt_.speed_feedforward_lead >= 0.0 && opt_.torque_feedforward_lead >= 0.0))
        throw std::invalid_argument("the feedforward leads must be >= 0");
    if (!(opt_.velocity_feedforward >= 0.0 && opt_.velocity_feedforward <= 1.0 && opt_.torque_feedforward >= 0.0 &&
          opt_.torque_feedforward <= 1.0))
        throw std::invalid_argument("velocity_feedforward and torque_feedforward must lie in [0, 1]");
    if (opt_.integrator != SimulationOptions::kEuler && opt_.integrator != SimulationOptions::kRK4)
        throw std::invalid_argument("integrator must be kEuler or kRK4");
    if (opt_.current_model != CurrentLoop::kEquivalent && opt_.current_model != CurrentLoop::kExplicit)
        throw std::invalid_argument("current_model must be kEquivalent or kExplicit");
    for (AxisCascade& ax : axes_) {
        ax.position.velocity_feedforward = opt_.velocity_feedforward;
        ax.speed.T = times_.speed;
        ax.current.T = times_.current;
        ax.current.model = opt_.current_model;
    }
    for (int j = 0; j < kJoints; ++j) {
        const CurrentLoop& c = axes_[j].current;
        if (c.model == CurrentLoop::kEquivalent ? !(c.T_Ei > 0.0) : !(c.R > 0.0 && c.L > 0.0))
            throw std::invalid_argument("axis " + std::to_string(j + 1) +
                                        ": the current loop needs T_Ei > 0, or R > 0 "
                                        "and L > 0 for the explicit model");
        if (!(c.K_m > 0.0)) throw std::invalid_argument("axis " + std::to_string(j + 1) + ": K_m must be > 0");
        // Explicit Euler on the friction law is stable for h * slope / inertia < 2; the rotor
        // inertia bounds the axis' inertia at the motor shaft from below.
        const Drive& d = dynamics.drives()[j];
        const GearFriction& f = d.friction;
        const double slope = f.max_slope();
        const double h = times_.current / opt_.substeps;
        // (The semi-implicit Euler takes an elastic axis' friction linearly implicitly, and with
        // link-side friction its rotor meets none: no bound here.)
        const bool implicit =
            d.elasticity.elastic() && (opt_.integrator == SimulationOptions::kEuler || d.elasticity.link_friction);
        if (!implicit && d.rotor_inertia > 0.0 && h * slope / d.rotor_inertia > 1.0)
            throw std::invalid_argument(
                "axis " + std::to_string(j + 1) + ": the gear friction is too stiff for the step of " + number(h) +
                " s (slope " + number(slope) + " Nm s/rad over rotor inertia " + number(d.rotor_inertia) +
                " kg m^2): check the rotor inertia, or give a larger smoothing_speed, or substeps >= " +
                whole_number(std::ceil(times_.current * slope / d.rotor_inertia)));
    }
}

int Simulator::elastic_substeps(const double* q_targets, std::size_t n_targets) const {
    // The mass matrix changes along the move: the fastest mode at up to 16 targets, evenly spaced.
    const std::size_t samples = std::min<std::size_t>(n_targets, 16);
    StiffestJoint worst;
    std::size_t worst_target = 0;
    for (std::size_t i = 0; i < samples; ++i) {
        const std::size_t k = samples == 1 ? 0 : i * (n_targets - 1) / (samples - 1);
        const StiffestJoint here = stiffest_joint(dyn_, Eigen::Map<const Vector6d>(q_targets + k * kJoints),
                                                  opt_.integrator == SimulationOptions::kRK4);
        if (here.rate > worst.rate) {
            worst = here;
            worst_target = k;
        }
    }
    const bool rk4 = opt_.integrator == SimulationOptions::kRK4;
    const double needed = std::ceil(times_.current * worst.rate / step_rate_limit(rk4));
    if (needed > opt_.max_substeps) {
        const JointElasticity& e = dyn_.drives()[worst.axis].elasticity;
        std::ostringstream msg;
        msg.precision(4);
        msg << "axis " << worst.axis + 1 << ": the elastic joint (stiffness " << e.stiffness << " Nm/rad, damping "
            << e.damping << " Nm s/rad, link-side inertia " << worst.link_inertia << " kg m^2, rotor "
            << worst.motor_inertia << " kg m^2 at the joint) gives the robot a fastest mode of " << worst.rate
            << " 1/s (" << worst.rate / (2.0 * M_PI) << " Hz) at target " << worst_target << "; "
            << (rk4 ? "rk4" : "euler") << " needs h * rate <= " << step_rate_limit(rk4) << ", so "
            << whole_number(needed) << " substeps of T_Ai = " << times_.current
            << " s, more than max_substeps = " << opt_.max_substeps << ". Lower the stiffness or raise max_substeps";
        throw std::invalid_argument(msg.str());
    }
    return std::max(opt_.substeps, static_cast<int>(needed));
}

SimulationLog Simulator::run(const double* q_targets, const double* v_targets, const double* a_targets,
                             std::size_t n_targets, const ProgressFunction& keep_going, const ProcessInputs& inputs) {
    if (n_targets == 0) throw std::invalid_argument("at least one joint target is needed");
    const bool elastic = dyn_.any_elastic();
    const int substeps = elastic ? elastic_substeps(q_targets, n_targets) : opt_.substeps;
    const std::size_t ticks_per_position = std::size_t(current_per_speed_) * speed_per_position_;
    const std::size_t total_ticks =
        (n_targets - 1) * ticks_per_position + std::size_t(std::ceil(opt_.settle_time / times_.current - 1e-9));
    const std::size_t speed_ticks = total_ticks / current_per_speed_;

    SimulationLog log;
    log.substeps = substeps;
    log.elastic = elastic;
    size_channels(log, speed_ticks / opt_.log_every + 1);

    ClosedLoop loop(dyn_, axes_, times_, opt_, limits_, JointTargets{q_targets, v_targets, a_targets, n_targets},
                    inputs, substeps);
    std::size_t row = 0;
    for (std::size_t k = 0;; ++k) {  // k counts the samples of T_Ai
        if (k % current_per_speed_ == 0) {
            const double t = double(k) * times_.current;
            loop.measure_speed(k == 0);
            const std::size_t phase = k % ticks_per_position;
            if (phase == 0) {
                if (keep_going && (k / ticks_per_position) % kProgressEvery == 0 && !keep_going(t)) {
                    std::ostringstream msg;
                    msg << "the simulation was stopped at t = " << t << " s";
                    log.error = msg.str();
                    log.interrupted = true;
                    cut_to(log, row);
                    return log;
                }
                loop.position_step(std::min(k / ticks_per_position, n_targets - 1));
            }
            const Vector6d speed_ref = loop.speed_setpoint(double(phase) / double(ticks_per_position));
            if ((k / current_per_speed_) % opt_.log_every == 0)
                loop.log_row(log, row++, t, double(k) / double(ticks_per_position), speed_ref);
            if (std::string why = loop.divergence(t); !why.empty()) {
                log.error = std::move(why);
                cut_to(log, row);
                return log;
            }
            loop.speed_step(speed_ref, double(k) / double(ticks_per_position));
        }
        if (k == total_ticks) break;
        loop.current_step();
        loop.integrate(double(k) / double(ticks_per_position));
    }
    cut_to(log, row);
    return log;
}

}  // namespace servoarm
