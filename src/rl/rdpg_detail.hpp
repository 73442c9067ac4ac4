#pragma once
// Shared by the learner's source files (rdpg.cpp, imitation.cpp); not part of the library's interface.

#include "aorl/rl/rdpg.hpp"

namespace aorl::rl::detail {

/// The LSTM state of `lstm` at each window's first frame of `batch`, by `mode` (RdpgConfig::initial_state): zero, the
/// `stored` states of collection, or a burn-in over the frames before the window (without gradient).
LstmState initial_state(const LstmCell& lstm, const SequenceBatch& batch, InitialState mode, const LstmState& stored);

}  // namespace aorl::rl::detail
