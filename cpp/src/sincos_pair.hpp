// sin and cos of two angles at once, inline and without branches on the common path, for the
// forward kinematics and the chain's forward dynamics.
//
// glibc's sincos was most of an FK (six library calls per pose, each branching on the size of
// its argument) and a tenth of the simulator's forward dynamics. This one rounds n = x 2/pi to
// an integer, reduces r = x - n pi/2 to a double-double hi + lo with |hi| <= pi/4 (pi/2 in
// three pieces: n p1 and n p2 are exact for |n| <= 2^20, x - n p1 by Sterbenz's lemma, the rest
// by two-sums), evaluates sin and cos of hi by polynomials of degree 5 in hi^2 plus lo to first
// order, and puts the quadrant n mod 4 back by selects, on both lanes of a Pair (pair.hpp) at
// once.
//
// Accuracy: within 1 unit in the last place of std::sin and std::cos for |x| <= kSinCosPairLimit
// (cpp/tests/test_core.cpp checks random angles and the doubles next to every multiple of pi/2
// there, where the reduction cancels most); beyond it, a pair goes to std::sin and std::cos.
// S and C were fitted by cpp/tools/polynomial_coefficients.py: relative errors 3.6e-18 and
// 5.6e-20, below the rounding of the double arithmetic around them. sin(-0) = -0; NaN and
// infinities give NaN, as the C library does.
#pragma once

#include <cmath>

#include "pair.hpp"

namespace servoarm {

/// Largest |angle| [rad] that sincos_pair reduces itself (about 163 turns).
constexpr double kSinCosPairLimit = 1024.0;

/// sin and cos of both lanes of x [rad].
inline void sincos_pair(Pair x, Pair& sin_x, Pair& cos_x) {
    // S and C from the lowest power up (cpp/tools/polynomial_coefficients.py).
    constexpr double s[6] = {-0.1666666666666663,    0.008333333333322118,    -0.00019841269829588815,
                             2.7557313621165612e-06, -2.5050747731775284e-08, 1.5896228500367065e-10};
    constexpr double c[6] = {0.041666666666666595,    -0.0013888888888873054, 2.4801587288850365e-05,
                             -2.7557314178948075e-07, 2.087570079852449e-09,  -1.1358534433563243e-11};
    constexpr double kHalfPi1 = 1.5707963267341256, kHalfPi2 = 6.077100506303966e-11, kHalfPi3 = 2.0222662487959506e-21,
                     kTwoOverPi = 0.63661977236758138;
    // 1.5 * 2^52: a sum with it is rounded to an integer, which its lowest mantissa bits hold.
    constexpr double kRound = 6755399441055744.0;
    const PairBits sign = bits_of(Pair{-0.0, -0.0});
    const PairBits large = pair_of(bits_of(x) & ~sign) > kSinCosPairLimit;
    if (large[0] | large[1]) {
        for (int i = 0; i < 2; ++i) {
            sin_x[i] = std::sin(x[i]);
            cos_x[i] = std::cos(x[i]);
        }
        return;
    }
    const Pair shifted = x * kTwoOverPi + kRound;
    const Pair n = shifted - kRound;
    const PairBits quadrant = bits_of(shifted);  // n mod 4 in its two lowest bits
    const Pair t = x - n * kHalfPi1, w = n * kHalfPi2;
    const Pair r = t - w, back = r - t;
    const Pair err = ((t - (r - back)) - (w + back)) - n * kHalfPi3;
    const Pair zero = {0.0, 0.0};
    const Pair hi = n == zero ? x : r + err;  // for n = 0 exactly x, with the sign of a zero
    const Pair lo = (r - hi) + err;
    // Estrin's scheme: shorter dependency chains than Horner's.
    const Pair z = hi * hi, z2 = z * z, z4 = z2 * z2;
    const Pair sp = (s[0] + s[1] * z) + (s[2] + s[3] * z) * z2 + (s[4] + s[5] * z) * z4;
    const Pair cp = (c[0] + c[1] * z) + (c[2] + c[3] * z) * z2 + (c[4] + c[5] * z) * z4;
    // sin(hi + lo) = sin hi + lo cos hi and cos(hi + lo) = cos hi - lo sin hi to first order in lo;
    // sin on |hi| <= pi/4 has the sign of hi, also for hi = -0, which adding +0 would lose.
    Pair sin_r = hi + (hi * z * sp + lo * (1.0 - 0.5 * z));
    sin_r = pair_of(bits_of(sin_r) | (bits_of(hi) & sign));
    const Pair half_z = 0.5 * z, one_minus = 1.0 - half_z;  // 1 - z/2 and its rounding error next
    const Pair cos_r = one_minus + (((1.0 - one_minus) - half_z) + (z2 * cp - hi * lo));
    // Quadrants 1 and 3 swap sin and cos; sin changes sign in quadrants 2 and 3, cos in 1 and 2.
    const PairBits odd = (quadrant & 1) != 0;
    const PairBits sin_sign = ((quadrant & 2) != 0) & sign, cos_sign = (((quadrant + 1) & 2) != 0) & sign;
    sin_x = pair_of(bits_of(odd ? cos_r : sin_r) ^ sin_sign);
    cos_x = pair_of(bits_of(odd ? sin_r : cos_r) ^ cos_sign);
}

/// sin and cos of each of the N angles x[0..N-1] [rad], N even, in pairs.
template <int N>
inline void sincos_each(const double* x, double* sin_x, double* cos_x) {
    static_assert(N % 2 == 0, "sincos_each takes the angles in pairs");
    for (int i = 0; i < N; i += 2) {
        Pair s, c;
        sincos_pair(Pair{x[i], x[i + 1]}, s, c);
        sin_x[i] = s[0], sin_x[i + 1] = s[1], cos_x[i] = c[0], cos_x[i + 1] = c[1];
    }
}

}  // namespace servoarm
