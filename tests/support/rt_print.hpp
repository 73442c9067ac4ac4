#pragma once
// Lets GoogleTest print a runtime gate by its name ("hard_sigmoid_keras") in parametrised test output instead of a
// byte dump of the enum.

#include <ostream>

#include "aorl/rt/model.hpp"

namespace aorl::rt {

inline void PrintTo(Gate gate, std::ostream* os) { *os << to_string(gate); }

}  // namespace aorl::rt
