#include "aorl/loop/residual_env.hpp"

#include <algorithm>

namespace aorl::loop {

ResidualEnvironment::ResidualEnvironment(Environment& inner, control::Controller& base)
    : inner_(inner),
      base_(base),
      base_command_(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(inner.action_size()))),
      total_(base_command_),
      applied_(base_command_) {
  step_.observation = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(observation_size()));
  step_.applied = base_command_;
}

void ResidualEnvironment::take(const Step& inner_step) {
  const Eigen::Index O = static_cast<Eigen::Index>(inner_.observation_size());
  step_.observation.head(O) = inner_step.observation;
  step_.observation.tail(base_command_.size()) = base_command_;
  step_.reward = inner_step.reward;
  step_.done = inner_step.done;
  step_.runaway = inner_step.runaway;
  step_.residual = inner_step.residual;
  step_.disturbance = inner_step.disturbance;
  step_.correction = inner_step.correction;
}

const Eigen::VectorXd& ResidualEnvironment::reset(std::uint64_t seed) {
  const Eigen::VectorXd& o = inner_.reset(seed);
  base_.reset();
  applied_.setZero();
  base_.act(o, applied_, base_command_);
  take(inner_.current());
  step_.observation.head(o.size()) = o;
  step_.applied.setZero();
  return step_.observation;
}

const Step& ResidualEnvironment::step(const Eigen::Ref<const Eigen::VectorXd>& correction) {
  total_ = base_command_ + correction;
  const Step& s = inner_.step(total_);
  if (s.applied.size() == total_.size()) {
    applied_ = s.applied;
  } else {
    const double limit = inner_.action_limit();
    for (Eigen::Index i = 0; i < total_.size(); ++i) applied_[i] = std::clamp(total_[i], -limit, limit);
  }
  step_.applied = applied_ - base_command_;
  base_.act(s.observation, applied_, base_command_);  // b_{t+1}
  take(s);
  return step_;
}

}  // namespace aorl::loop
