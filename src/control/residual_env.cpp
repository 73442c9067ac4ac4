#include "aorl/control/residual_env.hpp"

#include <algorithm>

namespace aorl::control {

ResidualBase::ResidualBase(Controller& base, std::size_t action_size)
    : base_(base),
      command_(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(action_size))),
      correction_(command_) {}

void ResidualBase::reset() {
  base_.reset();
  command_.setZero();
}

void ResidualBase::next(const Eigen::Ref<const Eigen::VectorXd>& observation,
                        const Eigen::Ref<const Eigen::VectorXd>& applied) {
  correction_ = applied - command_;
  base_.act(observation, applied, command_);
}

ResidualEnvironment::ResidualEnvironment(loop::Environment& inner, Controller& base)
    : inner_(inner),
      base_(base, inner.action_size()),
      total_(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(inner.action_size()))),
      applied_(total_) {
  step_.observation = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(observation_size()));
  step_.applied = total_;
}

void ResidualEnvironment::take(const loop::Step& inner_step) {
  const Eigen::Index O = static_cast<Eigen::Index>(inner_.observation_size());
  step_.observation.head(O) = inner_step.observation;
  step_.observation.tail(applied_.size()) = base_.command();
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
  base_.next(o, applied_);
  take(inner_.current());
  step_.applied.setZero();
  return step_.observation;
}

const loop::Step& ResidualEnvironment::step(const Eigen::Ref<const Eigen::VectorXd>& correction) {
  total_ = base_.command() + correction;
  const loop::Step& s = inner_.step(total_);
  if (s.applied.size() == total_.size()) {
    applied_ = s.applied;
  } else {
    const double limit = inner_.action_limit();
    for (Eigen::Index i = 0; i < total_.size(); ++i) applied_[i] = std::clamp(total_[i], -limit, limit);
  }
  base_.next(s.observation, applied_);  // c_t - b_t, then b_{t+1}
  step_.applied = base_.applied_correction();
  take(s);
  return step_;
}

}  // namespace aorl::control
