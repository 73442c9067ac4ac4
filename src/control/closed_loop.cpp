#include "aorl/control/closed_loop.hpp"

namespace aorl::control {

Telemetry run_closed_loop(loop::Environment& env, Controller& controller, std::uint64_t seed, std::size_t frames,
                          const std::function<void(std::size_t)>& progress) {
  const auto n = static_cast<Eigen::Index>(frames);
  const auto n_obs = static_cast<Eigen::Index>(env.observation_size());
  const auto n_act = static_cast<Eigen::Index>(env.action_size());
  Telemetry t;
  t.rate_hz = env.rate_hz();
  t.disturbance.resize(n, n_obs);
  t.residual.resize(n, n_obs);
  t.observation.resize(n, n_obs);
  t.command.resize(n, n_act);
  t.correction.resize(n, n_act);
  t.reward.resize(n);

  env.reset(seed);
  controller.reset();
  Eigen::VectorXd previous = Eigen::VectorXd::Zero(n_act);
  Eigen::VectorXd action = Eigen::VectorXd::Zero(n_act);
  std::uint64_t episode = 0;

  for (Eigen::Index k = 0; k < n; ++k) {
    // sense: record frame k as the environment presents it.
    const loop::Step& now = env.current();
    t.observation.row(k) = now.observation.transpose();
    t.residual.row(k) = now.residual.transpose();
    t.disturbance.row(k) = now.disturbance.transpose();
    t.correction.row(k) = now.correction.transpose();
    t.reward[k] = now.reward;

    // act, then apply: the command computed at frame k (what the corrector will receive after the lag).
    controller.act(now.observation, previous, action);
    const loop::Step& next = env.step(action);
    t.command.row(k) = next.applied.transpose();
    previous = next.applied;
    if (next.runaway) ++t.runaway_frames;

    if (next.done && k + 1 < n) {
      ++episode;
      env.reset(seed + episode);
      controller.reset();
      previous.setZero();
    }
    if (progress && (k + 1) % 5000 == 0) progress(static_cast<std::size_t>(k + 1));
  }
  return t;
}

}  // namespace aorl::control
