// The closed loop: six drive cascades (drive.hpp) against the multi-body model (dynamics.hpp),
// at the controllers' own sample times, driven by joint targets sampled at T_Ax.
//
// Units: s, rad, rad/s, Nm, A. Joint quantities are DH joint angles; the cascades run on the
// motor side (q_motor = gear_ratio * q_joint).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "servoarm/drive.hpp"
#include "servoarm/dynamics.hpp"
#include "servoarm/elastic_plant.hpp"
#include "servoarm/ik.hpp"
#include "servoarm/log_storage.hpp"

namespace servoarm {

/// The drive cascade of one axis (the paper's Figure 2). The Simulator sets what the run's
/// SampleTimes and SimulationOptions say: the sample times T, the current model and the velocity
/// feedforward.
struct AxisCascade {
    PositionController position;
    SpeedController speed;
    CurrentLoop current;
};

/// How to run the closed loop (the same fields as servoarm.drives.simulate.SimulationOptions).
struct SimulationOptions {
    enum Integrator { kEuler = 0, kRK4 = 1 };
    /// kEuler: semi-implicit Euler for the mechanics (one ABA per step), which sees the mean
    /// current over each step; kRK4: classic Runge-Kutta (four), with the current at the stage
    /// times. The current is integrated exactly in both (for the explicit loop with the back-EMF
    /// of the step's start).
    Integrator integrator = kEuler;
    int substeps = 1;                ///< integration steps per T_Ai
    int log_every = 1;               ///< log every n-th speed-controller sample
    double settle_time = 0.0;        ///< time after the last target [s]
    bool start_from_holding = true;  ///< integrators preset to the holding torques at the start
    /// The current loop of every axis: its first-order equivalent T_Ei, or the explicit R-L motor.
    CurrentLoop::Model current_model = CurrentLoop::kEquivalent;
    double velocity_feedforward = 0.0;  ///< 0..1 times the target speed, added to the speed setpoint
    /// 0..1 times the dynamic part of the model's motor torque of the targets (without gravity,
    /// which the speed controller's integral holds).
    double torque_feedforward = 0.0;
    /// The feedforwards take the targets this much ahead [s]: the targets are known in advance,
    /// and what is fed forward reaches the axis that much later (for the speed: the position
    /// controller's dead time and the speed loop's lag; for the torque: the dead times and the
    /// current loop), so that the axis meets its target on time.
    double speed_feedforward_lead = 0.0;
    double torque_feedforward_lead = 0.0;
    bool fine_interpolation = false;  ///< speed setpoint interpolated linearly over T_Ax
    /// With elastic joints `substeps` is the least: the simulator takes as many more as the
    /// stiffest joint needs (elastic_plant.hpp, step_rate_limit), and refuses a robot that needs
    /// more than max_substeps.
    int max_substeps = 64;
    /// The deflection theta - q [rad] of the elastic joints at the start, at rest; without it the
    /// springs start carrying the holding torques (or nothing, if not start_from_holding).
    bool preset_deflection = false;
    std::array<double, kJoints> initial_deflection{};
};

/// Series on the targets' grid, (n_targets, 6) row-major, one row per T_Ax from t = 0, linear
/// between rows and held after the last; each may be null.
struct ProcessInputs {
    /// The wrench of the process on the TCP [N, Nm], world frame, its moment about the TCP: it acts
    /// on the joints as J(q)^T w at the actual link angles q.
    const double* wrench = nullptr;
    /// Added to each speed controller's output before the torque limit [Nm, motor side].
    const double* motor_torque_feedforward = nullptr;
};

/// Bits of SimulationLog::saturation, per axis and sample.
enum Saturation : std::uint8_t { kTorqueLimit = 1, kVoltageLimit = 2, kSpeedLimit = 4, kJointLimit = 8 };

/// The log: `samples` rows; per-axis channels are (samples, 6), row-major.
struct SimulationLog {
    std::size_t samples = 0;
    LogChannel<double> t;                // [s]
    LogChannel<double> q, v;             // joint angle and speed [rad, rad/s]
    LogChannel<double> a;                // joint acceleration of the step that ended at t (0 at t = 0) [rad/s^2]
    LogChannel<double> q_ref;            // the target at t, linear between its samples [rad]
    LogChannel<double> following_error;  // q_ref - q [rad]
    LogChannel<double> motor_torque;     // K_m i [Nm]
    LogChannel<double> current;          // [A]
    LogChannel<double> speed_ref;        // motor speed setpoint from the position controller, before the filter [rad/s]
    LogChannel<double> motor_speed;      // measured motor speed (encoder difference) [rad/s]
    LogChannel<double> torque_command;   // the speed controller's output, feedforward included [Nm]
    // Only with elastic joints (else empty): the motor side over the gear ratio, and tau_s.
    LogChannel<double> motor_angle;       // theta [rad]; = q on rigid axes
    LogChannel<double> motor_velocity;    // theta' [rad/s]; = v on rigid axes
    LogChannel<double> spring_torque;     // tau_s [Nm]; 0 on rigid axes
    bool elastic = false;                 // the robot has elastic joints: the three channels above are filled
    int substeps = 1;                     // the integration steps per T_Ai that were taken
    LogChannel<std::uint8_t> saturation;  // Saturation bits
    std::string error;                    // empty, or why the run stopped early (the log goes up to then)
    bool interrupted = false;             // stopped by the caller's progress function, not by a fault
};

/// Called with the simulated time [s] every kProgressEvery position-controller samples; the
/// run stops (log.interrupted) when it returns false.
using ProgressFunction = std::function<bool(double)>;
constexpr std::size_t kProgressEvery = 25;

class Simulator {
public:
    /// Throws std::invalid_argument if the sample times are not whole multiples of each other,
    /// or if an axis' friction is too stiff for the integration step (its Coulomb law's slope
    /// over the rotor inertia times the step must stay below 1: more substeps, or a wider smooth
    /// zero crossing). Joint angles outside `limits` are flagged kJointLimit, not stopped.
    /// `dynamics` is the run's workspace (its payload included): the Simulator uses it, and it
    /// must outlive the Simulator.
    Simulator(Dynamics& dynamics, const std::array<AxisCascade, kJoints>& axes, const SampleTimes& times,
              const SimulationOptions& options, const JointLimits& limits);

    /// Run with joint targets (n, 6) at T_Ax [rad] and, optionally (may be null), their speeds
    /// [rad/s] and accelerations [rad/s^2] for the feedforward, and the process inputs. Starts at
    /// rest at the first target. If the state diverges the run stops, and the log (up to then)
    /// says where. Throws std::invalid_argument if an elastic joint needs more than max_substeps.
    SimulationLog run(const double* q_targets, const double* v_targets, const double* a_targets, std::size_t n_targets,
                      const ProgressFunction& keep_going = {}, const ProcessInputs& inputs = {});

private:
    /// The substeps per T_Ai that the elastic joints need along the targets (opt_.substeps at least).
    int elastic_substeps(const double* q_targets, std::size_t n_targets) const;

    Dynamics& dyn_;
    std::array<AxisCascade, kJoints> axes_;
    SampleTimes times_;
    SimulationOptions opt_;
    JointLimits limits_;
    int current_per_speed_ = 1, speed_per_position_ = 1;
};

}  // namespace servoarm
