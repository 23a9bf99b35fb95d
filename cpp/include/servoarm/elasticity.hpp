// The gear of an axis as a spring and a damper with a backlash dead zone between the motor side
// (rotor and gear input) and the link side (DESIGN.md, round 2). Per axis, in joint-side units
// (theta is the motor angle over the gear ratio G):
//   motor side  G^2 J_m theta'' = G tau_m - tau_s - G f(G theta')        (f: the gear friction)
//   link side   M(q) q'' + h(q, q') = tau_s (+ J(q)^T w for a process wrench w)
//   tau_s = c phi(theta - q) + d (theta' - q')
// phi is the dead zone of the total play b with rounded corners (see dead_zone).
//
// Units: rad, rad/s, Nm, Nm/rad, Nm s/rad.
#pragma once

namespace servoarm {

struct JointElasticity {
    double stiffness = 0.0;      ///< c [Nm/rad]; 0: a rigid joint (motor and link move as one)
    double damping = 0.0;        ///< d [Nm s/rad]
    double backlash = 0.0;       ///< b, the total play [rad]
    bool link_feedback = false;  ///< the position loop reads the link encoder (q), else the motor's (theta)
    /// The gear friction acts on the link side, at the link speed (G f(G q') in the link equation,
    /// carried through the spring), else on the rotor (at G theta'). The same on a rigid joint.
    bool link_friction = false;

    bool elastic() const { return stiffness > 0.0; }

    /// Width of the dead zone's rounded corners [rad]: a tenth of the play.
    double smoothing() const { return 0.1 * backlash; }

    /// phi(x) [rad] of the deflection x = theta - q [rad]: x - b/2 beyond the play, x + b/2 below
    /// it, 0 inside, with hyperbolic corners of width e = smoothing():
    ///   phi(x) = x + (sqrt((x - b/2)^2 + e^2) - sqrt((x + b/2)^2 + e^2)) / 2,
    /// smooth, odd and increasing, within b/2 of x everywhere; phi(x) = x without play.
    double dead_zone(double x) const;

    /// The integral of phi from 0 to x [rad^2]: the spring's energy is c times it.
    double dead_zone_energy(double x) const;

    /// The deflection x [rad] with phi(x) = y (phi is increasing, and x lies within b/2 of y).
    double dead_zone_inverse(double y) const;

    /// tau_s [Nm] for the deflection x = theta - q [rad] and its rate [rad/s].
    double torque(double x, double rate) const { return stiffness * dead_zone(x) + damping * rate; }
};

}  // namespace servoarm
