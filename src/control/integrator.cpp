#include "aorl/control/integrator.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <vector>

#include "aorl/control/closed_loop.hpp"
#include "aorl/core/error.hpp"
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

namespace {

// A scan's runs sorted by gain (for reporting), and the best of them.
GainSearch by_gain(const GainSearch& result) {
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

}  // namespace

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

  return by_gain(result);
}

GainSearch tune_integrator_on(
    loop::Environment& env, std::size_t frames, std::uint64_t seed, const GainSearch& done,
    const std::function<void(std::size_t run, std::size_t runs, double gain, double rms)>& on_run, double max_gain,
    double step) {
  if (done.gains.size() != done.rms_values.size()) {
    fail("gain search: {} gains but {} RMS values to resume from", done.gains.size(), done.rms_values.size());
  }
  GainSearch result;
  std::vector<double> coarse_gains;
  for (int i = 1; step * i <= max_gain + 1e-12; ++i) coarse_gains.push_back(step * i);
  std::size_t runs = coarse_gains.size() + 8;  // the fine scan's count is known once the coarse one has run
  auto evaluate = [&](double gain) {
    // A gain measured before the interruption (the same expression gives the same double) is taken as it was.
    const auto it = std::find(done.gains.begin(), done.gains.end(), gain);
    double value = 0.0;
    if (it != done.gains.end()) {
      value = done.rms_values[static_cast<std::size_t>(it - done.gains.begin())];
    } else {
      Integrator integrator(gain, 0.0, env.action_size());
      const Telemetry t = run_closed_loop(env, integrator, seed, frames);
      value = stats::rms(t.observation).total;
    }
    result.gains.push_back(gain);
    result.rms_values.push_back(std::isfinite(value) ? value : std::numeric_limits<double>::infinity());
    if (on_run && it == done.gains.end()) on_run(result.gains.size(), runs, gain, value);
  };
  for (double g : coarse_gains) evaluate(g);
  auto best = [&] {
    const auto it = std::min_element(result.rms_values.begin(), result.rms_values.end());
    return result.gains[static_cast<std::size_t>(it - result.rms_values.begin())];
  };
  const double coarse = best();
  std::vector<double> fine_gains;
  for (int j = -4; j <= 4; ++j) {
    const double g = coarse + j * step / 5.0;
    if (j != 0 && g > 0.0 && g <= max_gain + 1e-12) fine_gains.push_back(g);
  }
  runs = coarse_gains.size() + fine_gains.size();
  for (double g : fine_gains) evaluate(g);
  return by_gain(result);
}

}  // namespace aorl::control
