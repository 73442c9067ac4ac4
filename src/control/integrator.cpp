#include "aorl/control/integrator.hpp"

#include <algorithm>
#include <cmath>

#include "aorl/control/closed_loop.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/core/units.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::control {

Integrator::Integrator(double gain, double leak, std::size_t action_size)
    : gain_(gain), leak_(leak), integrated_(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(action_size))) {}

void Integrator::reset() { integrated_.setZero(); }

void Integrator::act(const Eigen::Ref<const Eigen::VectorXd>& observation, const Eigen::Ref<const Eigen::VectorXd>&,
                     Eigen::Ref<Eigen::VectorXd> action) {
  action = gain_ * units::kRadPerLambdaD * observation - leak_ * integrated_;
  integrated_ += action;
}

GainSearch tune_integrator(const config::Scenario& scenario, double seconds, std::uint64_t seed) {
  config::Scenario s = scenario;
  const auto frames = static_cast<std::size_t>(std::llround(seconds * s.loop.rate_hz));
  s.loop.episode_length = static_cast<int>(frames);
  loop::TipTiltEnvironment env(s);

  GainSearch result;
  auto evaluate = [&](double gain) {
    Integrator integrator(gain, 0.0, env.action_size());
    const control::Telemetry t = control::run_closed_loop(env, integrator, seed, frames);
    const double value = stats::rms(t.residual).total;
    result.gains.push_back(gain);
    result.rms_values.push_back(std::isfinite(value) ? value : std::numeric_limits<double>::infinity());
    return result.rms_values.back();
  };
  auto best_of = [&] {
    const auto it = std::min_element(result.rms_values.begin(), result.rms_values.end());
    return result.gains[static_cast<std::size_t>(it - result.rms_values.begin())];
  };

  const double limit = stats::integrator_gain_limit(s.loop.lag_frames);
  for (int i = 1; 0.02 * i < limit; ++i) evaluate(0.02 * i);
  const int coarse_milli = static_cast<int>(std::lround(best_of() * 1000.0));
  for (int j = coarse_milli - 20; j <= coarse_milli + 20; ++j) {
    const double g = 0.001 * j;
    if (j % 20 != 0 && g > 0.0 && g < limit) evaluate(g);
  }

  // Sort the scan by gain for reporting, then pick the best.
  std::vector<std::size_t> order(result.gains.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return result.gains[a] < result.gains[b]; });
  GainSearch sorted;
  for (std::size_t i : order) {
    sorted.gains.push_back(result.gains[i]);
    sorted.rms_values.push_back(result.rms_values[i]);
  }
  const auto it = std::min_element(sorted.rms_values.begin(), sorted.rms_values.end());
  sorted.gain = sorted.gains[static_cast<std::size_t>(it - sorted.rms_values.begin())];
  sorted.rms = *it;
  return sorted;
}

}  // namespace aorl::control
