// Single-call forms of FK, Jacobian, IK and the Pose check for Python (see single_calls.cpp).
#pragma once

#include <nanobind/nanobind.h>

namespace servoarm {
void bind_single_calls(nanobind::module_& m);
}
