#pragma once
// Evaluation episodes of a controller on an environment: the residual RMS a learner compares its policies by.
// Torch-free.

#include <cstdint>
#include <vector>

#include "aorl/control/controller.hpp"
#include "aorl/loop/environment.hpp"

namespace aorl::rl {

/// Residual RMS of evaluation episodes, lambda/D.
struct EvaluationRms {
  double rms = 0.0;          ///< Over the frames t = 1 .. T of all episodes.
  double rms_settled = 0.0;  ///< Over the frames t > settle_frames only: the steady state, without the start-up.
};

/// Runs one episode per seed with `controller` on `env` (both reset at each start, a_{-1} = 0, no exploration) and
/// returns the residual RMS over all frames and over the frames after the first `settle_frames` of each episode.
EvaluationRms evaluate(loop::Environment& env, control::Controller& controller, const std::vector<std::uint64_t>& seeds,
                       std::size_t settle_frames);

/// evaluate(...).rms: the residual RMS sqrt(<|r_t|^2>) over the frames t = 1 .. T of all episodes, lambda/D.
double evaluate_rms(loop::Environment& env, control::Controller& controller, const std::vector<std::uint64_t>& seeds);

}  // namespace aorl::rl
