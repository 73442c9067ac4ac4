#include "aorl/rl/toy_environment.hpp"

#include <cmath>
#include <numbers>

#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"

namespace aorl::rl {

ToyEnvironment::ToyEnvironment(const ToyEnvironmentParams& params) : params_(params) {
  if (params.axes < 1) fail("toy environment: axes must be >= 1, got {}", params.axes);
  if (params.lag_frames < 1) fail("toy environment: lag_frames must be >= 1, got {}", params.lag_frames);
  if (params.episode_length < 1) fail("toy environment: episode_length must be >= 1");
  if (!(params.rate_hz > 0.0) || !(params.action_limit_rad > 0.0) || !(params.reward_scale_lambda_d > 0.0)) {
    fail("toy environment: rate_hz, action_limit_rad and reward_scale_lambda_d must be > 0");
  }
  for (const auto& v : params.vibrations) {
    if (v.axis < 0 || v.axis >= params.axes) fail("toy environment: vibration axis {} out of range", v.axis);
  }
  const auto n = static_cast<Eigen::Index>(params.axes);
  for (auto* v : {&step_.observation, &step_.residual, &step_.disturbance, &step_.correction, &step_.applied}) {
    v->setZero(n);
  }
  pending_.setZero(n, params.lag_frames);
  phase_rad_.assign(params.vibrations.size(), 0.0);
}

const Eigen::VectorXd& ToyEnvironment::reset(std::uint64_t seed) {
  rng_ = Rng(mix_seed(seed));
  for (auto& p : phase_rad_) p = params_.random_phase ? uniform(rng_, 0.0, 2.0 * std::numbers::pi) : 0.0;
  pending_.setZero();
  step_.correction.setZero();
  step_.applied.setZero();
  step_.done = false;
  frame_ = 0;
  sense();
  return step_.observation;
}

const loop::Step& ToyEnvironment::step(const Eigen::Ref<const Eigen::VectorXd>& action) {
  // Queue a_t (clipped) and apply the command that has waited lag_frames: DM_{t+1} = DM_t + a_{t+1-tau}.
  const auto lag = static_cast<std::size_t>(params_.lag_frames);
  const double limit = params_.action_limit_rad;
  step_.applied = action.cwiseMax(-limit).cwiseMin(limit);
  pending_.col(static_cast<Eigen::Index>(frame_ % lag)) = step_.applied;
  // Slot (t+1) % tau holds a_{t+1-tau}, or zero while t+1 < tau (nothing written there yet in this episode).
  ++frame_;
  step_.correction += pending_.col(static_cast<Eigen::Index>(frame_ % lag));
  sense();
  step_.done = frame_ >= static_cast<std::size_t>(params_.episode_length);
  return step_;
}

void ToyEnvironment::sense() {
  const double t = static_cast<double>(frame_) / params_.rate_hz;
  step_.disturbance.setZero();
  for (std::size_t i = 0; i < params_.vibrations.size(); ++i) {
    const auto& v = params_.vibrations[i];
    step_.disturbance[v.axis] += v.amplitude_lambda_d * std::sin(2.0 * std::numbers::pi * v.frequency_hz * t +
                                                                  phase_rad_[i]);
  }
  step_.residual = step_.disturbance - step_.correction / units::kRadPerLambdaD;
  step_.runaway = params_.runaway_lambda_d > 0.0 && step_.residual.cwiseAbs().maxCoeff() > params_.runaway_lambda_d;
  for (Eigen::Index i = 0; i < step_.observation.size(); ++i) {
    double o = step_.residual[i];
    if (params_.sensor_range_lambda_d > 0.0) {
      o = std::fmax(-params_.sensor_range_lambda_d, std::fmin(params_.sensor_range_lambda_d, o));
    }
    if (params_.noise_rms_lambda_d > 0.0) o += params_.noise_rms_lambda_d * standard_normal(rng_);
    step_.observation[i] = o;
  }
  const double b = params_.reward_scale_lambda_d;
  step_.reward = -step_.observation.squaredNorm() / (b * b);
}

}  // namespace aorl::rl
