#include "aorl/loop/tiptilt_env.hpp"

#include <algorithm>
#include <cmath>

#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"
#include "aorl/disturbance/sources.hpp"

namespace aorl::loop {

disturbance::Sum make_disturbance(const config::DisturbanceParams& params) {
  disturbance::Sum sum(2);
  for (const auto& v : params.vibration) sum.add(std::make_unique<disturbance::Vibration>(v));
  if (params.power_law) sum.add(std::make_unique<disturbance::PowerLaw>(*params.power_law));
  if (params.varying_vibration) sum.add(std::make_unique<disturbance::VaryingVibration>(*params.varying_vibration));
  if (params.replay) sum.add(std::make_unique<disturbance::Replay>(*params.replay));
  return sum;
}

TipTiltEnvironment::TipTiltEnvironment(const config::Scenario& scenario)
    : scenario_(scenario),
      disturbance_(make_disturbance(scenario.disturbance)),
      delay_(scenario.loop.lag_frames, scenario.loop.lag_frames + scenario.loop.lag_jitter_frames,
             scenario.loop.lag_jitter_dwell_frames) {
  if (scenario_.telescope) {
    fail("scenario '{}' has a [telescope] table: it is a high-order loop (loop::HighOrderEnvironment, "
         "docs/highorder.md), which the tip/tilt loop does not run", scenario_.name);
  }
  if (scenario_.sensor.model == "optics") imager_ = std::make_unique<optics::TipTiltImager>(scenario_.optics);
  const auto slots = static_cast<std::size_t>(scenario_.loop.lag_frames + scenario_.loop.lag_jitter_frames + 1);
  positions_ = Eigen::MatrixXd::Zero(2, static_cast<Eigen::Index>(slots));
  lags_.assign(slots, scenario_.loop.lag_frames);
  clipped_.assign(slots, false);
  for (Eigen::VectorXd* v : {&step_.observation, &step_.residual, &step_.disturbance, &step_.correction,
                             &step_.applied}) {
    *v = Eigen::VectorXd::Zero(2);
  }
}

const Eigen::VectorXd& TipTiltEnvironment::reset(std::uint64_t seed) {
  const RandomStreams streams(seed);
  disturbance_.reset(streams, episode_length(), rate_hz());
  noise_rng_ = streams.stream("sensor_noise");
  delay_.restart(streams.stream("bench_delay"));
  positions_.setZero();
  std::fill(lags_.begin(), lags_.end(), scenario_.loop.lag_frames);
  std::fill(clipped_.begin(), clipped_.end(), false);
  shown_ = -1;
  frame_ = 0;
  step_.correction.setZero();
  step_.applied.setZero();
  step_.done = false;
  disturbance_.value(frame_, step_.disturbance);
  sense();
  return step_.observation;
}

const Step& TipTiltEnvironment::step(const Eigen::Ref<const Eigen::VectorXd>& action) {
  const double limit = scenario_.loop.action_limit_rad;
  const int lag = scenario_.loop.lag_frames;
  const int jitter = scenario_.loop.lag_jitter_frames;
  const auto slots = static_cast<std::int64_t>(lags_.size());
  const auto slot = [slots](std::int64_t k) { return static_cast<std::size_t>(k % slots); };

  // queue: a_t (clipped) moves the commanded position, P_t = clip(P_{t-1} + a_t, +-stroke), shown from t + d_t on.
  for (Eigen::Index i = 0; i < 2; ++i) {
    const double a = std::isfinite(action[i]) ? action[i] : 0.0;
    step_.applied[i] = std::clamp(a, -limit, limit);
  }
  const auto t = static_cast<std::int64_t>(frame_);
  const std::size_t now = slot(t);
  auto position = positions_.col(static_cast<Eigen::Index>(now));
  position = positions_.col(static_cast<Eigen::Index>(slot(t + slots - 1))) + step_.applied;
  bool clipped = false;
  if (const double stroke = scenario_.loop.stroke_limit_rad; stroke > 0.0) {
    for (Eigen::Index i = 0; i < 2; ++i) {
      if (std::abs(position[i]) > stroke) {
        position[i] = std::clamp(position[i], -stroke, stroke);
        clipped = true;
      }
    }
  }
  clipped_[now] = clipped;
  lags_[now] = jitter > 0 ? delay_.next() : lag;
  ++frame_;

  // apply: the corrector shows the newest position whose time has come (a_k = 0, P_k = 0 for k < 0).
  const auto next = t + 1;
  std::int64_t k = next - lag;
  while (k >= 0 && k + lags_[slot(k)] > next) --k;
  const bool fresh = k != shown_;
  shown_ = k;
  if (k >= 0) {
    step_.correction = positions_.col(static_cast<Eigen::Index>(slot(k)));
  } else {
    step_.correction.setZero();
  }

  // sense: the disturbance of the new frame against the moved corrector.
  disturbance_.value(frame_, step_.disturbance);
  sense();
  step_.runaway = step_.runaway || (fresh && k >= 0 && clipped_[slot(k)]);
  step_.done = frame_ >= episode_length();
  return step_;
}

void TipTiltEnvironment::sense() {
  for (Eigen::Index i = 0; i < 2; ++i) {
    step_.residual[i] = step_.disturbance[i] - units::rad_to_lambda_d(step_.correction[i]);
  }
  if (imager_) {
    step_.observation = imager_->centre_of_gravity(step_.residual[0], step_.residual[1]);
  } else {
    step_.observation = step_.residual;
  }
  if (const double sigma = scenario_.sensor.noise_rms; sigma > 0.0) {
    for (Eigen::Index i = 0; i < 2; ++i) step_.observation[i] += sigma * standard_normal(noise_rng_);
  }
  const double b = scenario_.reward.scale;
  step_.reward = -step_.observation.squaredNorm() / (b * b);
  // The centre of gravity saturates and then falls once the PSF nears the field edge: flag it.
  step_.runaway = imager_ && step_.residual.cwiseAbs().maxCoeff() > scenario_.optics.focal_num_airy - 1.0;
}

}  // namespace aorl::loop
