#include "aorl/control/supervisor.hpp"

#include <cmath>

#include "aorl/core/error.hpp"

namespace aorl::control {

RangeGuard::RangeGuard(const SupervisorConfig& config) : config_(config) {
  if (!(config.observation_limit > 0.0) || !std::isfinite(config.observation_limit)) {
    fail("supervisor: the observation limit must be a positive number (lambda/D), got {}", config.observation_limit);
  }
  if (config.recover_frames < 1) fail("supervisor: recover_frames must be >= 1, got {}", config.recover_frames);
}

bool RangeGuard::update(const Eigen::Ref<const Eigen::VectorXd>& observation) {
  // A NaN observation counts as out of range.
  const bool in_range = (observation.array().abs() <= config_.observation_limit).all();
  if (!in_range) {
    engaged_ = true;
    calm_frames_ = 0;
  } else if (engaged_ && ++calm_frames_ >= config_.recover_frames) {
    engaged_ = false;
  }
  return engaged_;
}

void RangeGuard::reset() {
  engaged_ = false;
  calm_frames_ = 0;
}

Supervisor::Supervisor(Controller& primary, Controller& fallback, const SupervisorConfig& config,
                       std::size_t action_size)
    : primary_(primary),
      fallback_(fallback),
      guard_(config),
      primary_action_(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(action_size))),
      fallback_action_(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(action_size))) {}

void Supervisor::reset() {
  primary_.reset();
  fallback_.reset();
  guard_.reset();
}

void Supervisor::act(const Eigen::Ref<const Eigen::VectorXd>& observation,
                     const Eigen::Ref<const Eigen::VectorXd>& previous, Eigen::Ref<Eigen::VectorXd> action) {
  primary_.act(observation, previous, primary_action_);
  fallback_.act(observation, previous, fallback_action_);
  const bool was_engaged = guard_.engaged();
  const bool engaged = guard_.update(observation);
  ++counters_.frames;
  if (engaged && !was_engaged) ++counters_.takeovers;
  if (engaged) {
    ++counters_.fallback_frames;
    action = fallback_action_;
  } else {
    action = primary_action_;
  }
}

}  // namespace aorl::control
