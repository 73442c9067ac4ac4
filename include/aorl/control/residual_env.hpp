#pragma once
// Residual control: an environment whose action is a correction added to a base controller's command, so that a
// learner starts from the base (a zero correction is the base controller itself) and learns what to add to it.
//
// Frame t, with b_t the base's command for o_t (base.act(o_t, c_{t-1}), c the applied total commands):
//   observation (o_t, b_t)   -> the learner's correction r_t -> the inner environment steps with c_t = b_t + r_t.
// Step::applied is the applied correction, c_t - b_t (the total clipped by the inner environment, minus b_t); every
// other field is the inner environment's. The base sees the applied totals, so a predictive base keeps track of the
// corrector position the corrections moved. Rewards, residuals and episodes are those of the inner environment.

#include "aorl/control/controller.hpp"
#include "aorl/loop/environment.hpp"

namespace aorl::control {

/// The base controller's side of residual control, one frame at a time, shared by the learner's environment and the
/// acting policy (rl::RlPolicy) so that both compute b_t and the applied correction alike.
class ResidualBase {
 public:
  /// `base` is not owned and must outlive this; `action_size` is that of the loop.
  ResidualBase(Controller& base, std::size_t action_size);

  /// The episode start: the base reset, no command yet (the next frame's applied total is zero).
  void reset();
  /// Frame t: from the applied total c_{t-1} (zero at the episode start) and o_t, the applied correction
  /// c_{t-1} - b_{t-1} and the base's command b_t.
  void next(const Eigen::Ref<const Eigen::VectorXd>& observation, const Eigen::Ref<const Eigen::VectorXd>& applied);

  /// b_t (action units).
  const Eigen::VectorXd& command() const { return command_; }
  /// c_{t-1} - b_{t-1}, the correction the corrector took last frame (action units).
  const Eigen::VectorXd& applied_correction() const { return correction_; }

 private:
  Controller& base_;
  Eigen::VectorXd command_;     // b_t
  Eigen::VectorXd correction_;  // c_{t-1} - b_{t-1}
};

class ResidualEnvironment final : public loop::Environment {
 public:
  /// Wraps `inner` and `base` (neither owned; both must outlive this). The base is reset with every episode.
  ResidualEnvironment(loop::Environment& inner, Controller& base);

  /// The inner observation followed by the base's command: observation_size() = inner + action_size().
  std::size_t observation_size() const override { return inner_.observation_size() + inner_.action_size(); }
  std::size_t action_size() const override { return inner_.action_size(); }
  double action_limit() const override { return inner_.action_limit(); }
  std::size_t episode_length() const override { return inner_.episode_length(); }
  double rate_hz() const override { return inner_.rate_hz(); }

  const Eigen::VectorXd& reset(std::uint64_t seed) override;
  const loop::Step& step(const Eigen::Ref<const Eigen::VectorXd>& correction) override;
  const loop::Step& current() const override { return step_; }

 private:
  // Copies the inner step and appends b_t to its observation.
  void take(const loop::Step& inner_step);

  loop::Environment& inner_;
  ResidualBase base_;
  loop::Step step_;
  Eigen::VectorXd total_;    // c_t = b_t + r_t
  Eigen::VectorXd applied_;  // the applied c_t
};

}  // namespace aorl::control
