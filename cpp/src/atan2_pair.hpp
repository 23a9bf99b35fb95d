// atan2 of two pairs of arguments at once, inline and without branches, for the analytic IK.
//
// glibc's atan2 cost about 40 % of an 8-branch IK (20 calls, each a library call with
// data-dependent branches through the quadrants). This one reduces |y|/|x| (or |x|/|y|) to
// |r| <= tan(pi/8) with one division, evaluates atan(r) = r + r^3 P(r^2) with a polynomial of
// degree 10, and puts the octant back by selects, on both lanes of a Pair (pair.hpp) at once.
//
// Accuracy: within 2 units in the last place of std::atan2 for finite arguments (most results
// are equal to it; cpp/tests/test_core.cpp checks 1.6 million pairs). P was fitted to
// (atan(r) - r) / r^3 on [0, tan(pi/8)^2] by Lawson's iteratively weighted least squares in
// 60-digit arithmetic (cpp/tools/polynomial_coefficients.py): its relative error in atan is 1.3e-18,
// far below the rounding of the double arithmetic around it. atan2(+-0, +-0) gives the C
// library's signed zeros and +-pi; infinities and NaN are not handled (the IK never passes them).
#pragma once

#include "pair.hpp"

namespace servoarm {

/// atan2(y[i], x[i]) for both lanes [rad], in [-pi, pi].
inline Pair atan2_pair(Pair y, Pair x) {
    // P(s) from the lowest power up (cpp/tools/polynomial_coefficients.py).
    constexpr double c[11] = {-0.333333333333332,   0.19999999999953239,  -0.14285714280165734, 0.11111110782116784,
                              -0.09090897724220984, 0.07692059700060816,  -0.06663099015360718, 0.058478579578665243,
                              -0.05039184713797536, 0.038061999542875466, -0.017904890421965972};
    // pi/4, pi/2 and pi as the double nearest to each plus the rest.
    constexpr double kPi4Hi = 0.78539816339744828, kPi4Lo = 3.061616997868383e-17;
    constexpr double kPi2Hi = 1.5707963267948966, kPi2Lo = 6.123233995736766e-17;
    constexpr double kPiHi = 3.1415926535897931, kPiLo = 1.2246467991473532e-16;
    constexpr double kTanPi8 = 0.41421356237309503;
    const Pair zero = {0.0, 0.0}, one = {1.0, 1.0};
    const PairBits sign = bits_of(Pair{-0.0, -0.0});
    const Pair ax = pair_of(bits_of(x) & ~sign), ay = pair_of(bits_of(y) & ~sign);
    const PairBits steep = ay > ax;
    const Pair hi = steep ? ay : ax, lo = steep ? ax : ay;
    // r = tan(atan(lo / hi) - pi/4) for lo / hi above tan(pi/8), else lo / hi (0 for 0 / 0).
    const PairBits upper = lo > kTanPi8 * hi;
    const Pair r = (upper ? lo - hi : lo) / (upper ? hi + lo : (hi == zero ? one : hi));
    // Estrin's scheme: shorter dependency chains than Horner's.
    const Pair s = r * r;
    const Pair s2 = s * s, s4 = s2 * s2, s8 = s4 * s4;
    const Pair p01 = c[0] + c[1] * s, p23 = c[2] + c[3] * s, p45 = c[4] + c[5] * s, p67 = c[6] + c[7] * s,
               p89 = c[8] + c[9] * s;
    const Pair p03 = p01 + p23 * s2, p47 = p45 + p67 * s2, p8a = p89 + c[10] * s2;
    const Pair p = p03 + p47 * s4 + p8a * s8;
    Pair a = r + (r * s * p + (upper ? kPi4Lo + zero : zero));
    a = upper ? kPi4Hi + a : a;                                                // atan(lo / hi) in [0, pi/4]
    a = steep ? (kPi2Hi - a) + kPi2Lo : a;                                     // atan(|y| / |x|) in [0, pi/2]
    const PairBits left = pair_of(bits_of(one) | (bits_of(x) & sign)) < zero;  // x < 0 or x = -0
    a = left ? (kPiHi - a) + kPiLo : a;                                        // atan2(|y|, x) in [0, pi]
    return pair_of(bits_of(a) | (bits_of(y) & sign));
}

}  // namespace servoarm
