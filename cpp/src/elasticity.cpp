#include "servoarm/elasticity.hpp"

#include <cmath>

namespace servoarm {
namespace {

/// The integral of sqrt(u^2 + e^2) du from 0 to u.
double hyperbola_area(double u, double e) { return 0.5 * (u * std::sqrt(u * u + e * e) + e * e * std::asinh(u / e)); }

}  // namespace

double JointElasticity::dead_zone(double x) const {
    if (!(backlash > 0.0)) return x;
    const double half = 0.5 * backlash, e = smoothing();
    // The difference of the two roots, written without cancellation for large |x|.
    const double lower = std::sqrt((x - half) * (x - half) + e * e), upper = std::sqrt((x + half) * (x + half) + e * e);
    return x - 2.0 * x * half / (lower + upper);
}

double JointElasticity::dead_zone_energy(double x) const {
    if (!(backlash > 0.0)) return 0.5 * x * x;
    const double half = 0.5 * backlash, e = smoothing();
    return 0.5 * x * x + 0.5 * (hyperbola_area(x - half, e) - hyperbola_area(x + half, e)) + hyperbola_area(half, e);
}

double JointElasticity::dead_zone_inverse(double y) const {
    if (!(backlash > 0.0)) return y;
    double lo = y - 0.5 * backlash, hi = y + 0.5 * backlash;
    for (int i = 0; i < 200 && lo < hi; ++i) {
        const double mid = 0.5 * (lo + hi);
        if (mid <= lo || mid >= hi) break;  // as close as doubles get
        (dead_zone(mid) < y ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
}

}  // namespace servoarm
