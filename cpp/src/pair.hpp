// Two doubles in one SSE2 register (part of the x86-64 baseline: no -m flags, see CMakeLists.txt),
// as GCC/Clang vectors: arithmetic acts per lane, comparisons give masks of all ones or zeros per
// lane, and ?: on a mask selects per lane. The inline atan2 and sincos of the kinematics use them.
#pragma once

// The inline atan2 and sincos rely on IEEE rounding of every operation (two-sums, exact
// products, the rounding constant 1.5 * 2^52), which -ffast-math lets the compiler undo.
#ifdef __FAST_MATH__
#error "servoarm's kinematics need IEEE arithmetic: build without -ffast-math / -Ofast"
#endif

#include <cstdint>
#include <cstring>

namespace servoarm {

using Pair = double __attribute__((vector_size(16)));
using PairBits = std::int64_t __attribute__((vector_size(16)));

inline PairBits bits_of(Pair v) {
    PairBits b;
    std::memcpy(&b, &v, sizeof b);
    return b;
}
inline Pair pair_of(PairBits b) {
    Pair v;
    std::memcpy(&v, &b, sizeof v);
    return v;
}

}  // namespace servoarm
