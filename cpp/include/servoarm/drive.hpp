// The drive cascade of one axis, as in the paper's Figure 2: a position P controller at T_Ax,
// a speed PI controller with setpoint filter at T_An, and the current loop (its first-order
// equivalent or an explicit R-L motor with a PI current controller). All on the motor side:
// angles [rad] and speeds [rad/s] of the motor shaft, torques [Nm] at the gearbox input.
//
// Each controller reads its inputs at a sample instant and its output takes effect one sample
// later (computation dead time); between samples outputs are held.
#pragma once

#include <cmath>

namespace servoarm {

/// The sample times of an axis' controllers [s]: the current loop T_Ai, the speed loop T_An and
/// the position loop T_Ax (the paper's Table 1: 125 us, 125 us, 4 ms).
struct SampleTimes {
    double current = 125e-6;
    double speed = 125e-6;
    double position = 4e-3;
};

/// The computation dead time of a sampled controller: the output computed at one sample instant
/// takes effect at the next and is then held for one sample. Start it with reset() (an Eigen
/// vector is left uninitialised by `{}`).
template <typename T>
struct DeadTime {
    T active{};   ///< in effect now
    T pending{};  ///< computed at this sample, in effect from the next

    void reset(const T& value) { active = pending = value; }
    /// At a sample instant: what was computed one sample ago takes effect, `next` waits.
    void advance(const T& next) {
        active = pending;
        pending = next;
    }
};

/// Position P controller with velocity feedforward: w* = K_v (x* - x) + k_v * v*.
struct PositionController {
    double K_v = 0.0;                   ///< [1/s]
    double velocity_feedforward = 0.0;  ///< k_v, 0..1 (the Simulator's SimulationOptions set it)
    double speed_limit = 0.0;           ///< |w*| limit [rad/s]; 0 = none
    bool saturated = false;             ///< the last output hit the speed limit

    double update(double x_ref, double x, double v_ref) {
        const double w = K_v * (x_ref - x) + velocity_feedforward * v_ref;
        saturated = speed_limit > 0.0 && std::fabs(w) > speed_limit;
        return saturated ? std::copysign(speed_limit, w) : w;
    }
};

/// Speed PI controller in velocity form with a PT1 setpoint filter (T_Gn), a torque limit and
/// anti-windup: the PI part keeps what remains of the clamped total after the feedforward.
struct SpeedController {
    double K_P = 0.0;           ///< [Nm s/rad]
    double T_n = 0.0;           ///< reset time [s]; 0 = no integral action (P only)
    double T_Gn = 0.0;          ///< setpoint filter [s]; 0 = none
    double torque_limit = 0.0;  ///< |M| limit [Nm]; 0 = none
    double T = 0.0;             ///< sample time T_An [s] (set by the Simulator)

    // State.
    double filtered = 0.0;   ///< filtered setpoint [rad/s]
    double error = 0.0;      ///< last control error [rad/s]
    double output = 0.0;     ///< last PI part of the (clamped) torque [Nm]
    bool saturated = false;  ///< the last output hit the torque limit

    void reset(double speed, double torque) {
        filtered = speed;
        error = 0.0;
        output = torque;
        saturated = false;
    }

    /// The torque command [Nm] for setpoint w_ref and measured speed w [rad/s], with a torque
    /// feedforward [Nm] added before the limit.
    double update(double w_ref, double w, double feedforward = 0.0) {
        filtered = T_Gn > 0.0 ? filtered + filter_gain() * (w_ref - filtered) : w_ref;
        const double e = filtered - w;
        // Velocity form: the P part acts on the change of the error, the I part on the error.
        const double pi = T_n > 0.0 ? output + K_P * ((e - error) + (T / T_n) * e) : K_P * e;
        double m = pi + feedforward;
        saturated = torque_limit > 0.0 && std::fabs(m) > torque_limit;
        if (saturated) m = std::copysign(torque_limit, m);
        error = e;
        output = m - feedforward;
        return m;
    }

private:
    /// The setpoint filter's gain per sample, 1 - exp(-T / T_Gn), computed again only when T or
    /// T_Gn changes (update() runs at every sample of every axis; the exp costs most of it).
    double filter_gain() {
        if (T != gain_T_ || T_Gn != gain_T_Gn_) {
            gain_T_ = T;
            gain_T_Gn_ = T_Gn;
            gain_ = 1.0 - std::exp(-T / T_Gn);
        }
        return gain_;
    }
    double gain_T_ = 0.0, gain_T_Gn_ = 0.0, gain_ = 0.0;
};

/// The current loop. kEquivalent: the closed loop as a first-order lag T_Ei from the torque
/// command to the motor torque (the paper). kExplicit: L di/dt = u - R i - k_e w with a PI
/// current controller at T_Ai (K_Pi, T_ni) and a voltage limit.
struct CurrentLoop {
    enum Model { kEquivalent = 0, kExplicit = 1 };
    Model model = kEquivalent;                           ///< set by the Simulator from its SimulationOptions
    double K_m = 1.0;                                    ///< torque constant [Nm/A]
    double T_Ei = 0.0;                                   ///< equivalent time constant [s]
    double R = 0.0, L = 0.0;                             ///< winding resistance [Ohm] and inductance [H]
    double k_e = 0.0;                                    ///< back-EMF constant [V s/rad]
    double K_Pi = 0.0, T_ni = 0.0, voltage_limit = 0.0;  ///< [V/A], [s], [V]
    double T = 0.0;                                      ///< sample time T_Ai [s] (set by the Simulator)

    // Controller state (explicit model).
    double error = 0.0, voltage = 0.0;
    bool saturated = false;

    /// Explicit model: the voltage for the next T_Ai from the current setpoint and current.
    double update(double i_ref, double i) {
        const double e = i_ref - i;
        double u = voltage + K_Pi * ((e - error) + (T_ni > 0.0 ? T / T_ni : 0.0) * e);
        saturated = voltage_limit > 0.0 && std::fabs(u) > voltage_limit;
        if (saturated) u = std::copysign(voltage_limit, u);
        error = e;
        voltage = u;
        return u;
    }

    /// The current relaxes as di/dt = (i_end - i) / tau under the held input (the current
    /// setpoint, or the voltage at motor speed w [rad/s]): returns tau [s], sets i_end [A].
    double relaxation(double input, double w, double& i_end) const {
        if (model == kEquivalent) {
            i_end = input;
            return T_Ei;
        }
        i_end = (input - k_e * w) / R;
        return L / R;
    }
};

}  // namespace servoarm
