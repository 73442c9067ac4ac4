#include "aorl/loop/tiptilt_env.hpp"

#include <algorithm>
#include <cmath>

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
    : scenario_(scenario), disturbance_(make_disturbance(scenario.disturbance)) {
  if (scenario_.sensor.model == "optics") imager_ = std::make_unique<optics::TipTiltImager>(scenario_.optics);
  pending_ = Eigen::MatrixXd::Zero(2, scenario_.loop.lag_frames);
  for (Eigen::VectorXd* v : {&step_.observation, &step_.residual, &step_.disturbance, &step_.correction,
                             &step_.applied}) {
    *v = Eigen::VectorXd::Zero(2);
  }
}

const Eigen::VectorXd& TipTiltEnvironment::reset(std::uint64_t seed) {
  const RandomStreams streams(seed);
  disturbance_.reset(streams, episode_length(), rate_hz());
  noise_rng_ = streams.stream("sensor_noise");
  pending_.setZero();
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

  // apply: queue a_t, and move the corrector by the command computed tau - 1 frames before it (a_{t+1-tau}).
  for (Eigen::Index i = 0; i < 2; ++i) {
    const double a = std::isfinite(action[i]) ? action[i] : 0.0;
    step_.applied[i] = std::clamp(a, -limit, limit);
  }
  pending_.col(static_cast<Eigen::Index>(frame_ % lag)) = step_.applied;
  ++frame_;
  step_.correction += pending_.col(static_cast<Eigen::Index>(frame_ % lag));
  bool clipped = false;
  if (const double stroke = scenario_.loop.stroke_limit_rad; stroke > 0.0) {
    for (Eigen::Index i = 0; i < 2; ++i) {
      if (std::abs(step_.correction[i]) > stroke) {
        step_.correction[i] = std::clamp(step_.correction[i], -stroke, stroke);
        clipped = true;
      }
    }
  }

  // sense: the disturbance of the new frame against the moved corrector.
  disturbance_.value(frame_, step_.disturbance);
  sense();
  step_.runaway = step_.runaway || clipped;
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
