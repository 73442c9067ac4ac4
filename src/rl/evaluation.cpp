#include "aorl/rl/evaluation.hpp"

#include <cmath>

namespace aorl::rl {

EvaluationRms evaluate(loop::Environment& env, control::Controller& controller, const std::vector<std::uint64_t>& seeds,
                       std::size_t settle_frames) {
  const auto A = static_cast<Eigen::Index>(env.action_size());
  Eigen::VectorXd previous(A), action(A), observation;
  double squared = 0.0, settled_squared = 0.0;
  std::size_t frames = 0, settled_frames = 0;
  for (const auto seed : seeds) {
    observation = env.reset(seed);
    controller.reset();
    previous.setZero();
    for (std::size_t t = 0; t < env.episode_length(); ++t) {
      controller.act(observation, previous, action);
      const auto& step = env.step(action);
      squared += step.residual.squaredNorm();
      ++frames;
      if (t >= settle_frames) {  // frame t + 1 of the episode
        settled_squared += step.residual.squaredNorm();
        ++settled_frames;
      }
      previous = step.applied.size() == A ? step.applied : action;
      observation = step.observation;
      if (step.done) break;
    }
  }
  EvaluationRms r;
  if (frames > 0) r.rms = std::sqrt(squared / static_cast<double>(frames));
  if (settled_frames > 0) r.rms_settled = std::sqrt(settled_squared / static_cast<double>(settled_frames));
  return r;
}

double evaluate_rms(loop::Environment& env, control::Controller& controller, const std::vector<std::uint64_t>& seeds) {
  return evaluate(env, controller, seeds, 0).rms;
}

}  // namespace aorl::rl
