// The chain dynamics (chain_dynamics.hpp) of a Pinocchio model of the kind Dynamics builds: six
// revolute z joints in series. Defined in dynamics.cpp, where the models live, so that the two
// are always built from the same data; declared here for the tests that compare them.
#pragma once

#include <pinocchio/multibody/model.hpp>

#include "servoarm/chain_dynamics.hpp"

namespace servoarm {

/// The model's joint placements, body inertias (every body appended to a joint, merged),
/// armature and gravity. Throws std::invalid_argument if the model is not six revolute z joints,
/// each the child of the one before.
ChainDynamics chain_dynamics_of(const pinocchio::Model& model);

}  // namespace servoarm
