#pragma once
// The real-time policy as an aorl::control::Controller, so that `aorl simulate` and `aorl evaluate` run exactly the
// code a real-time controller embeds (float32, clamping, fallback) on the simulated loop.

#include <string>

#include <Eigen/Core>

#include "aorl/control/controller.hpp"
#include "aorl/rt/model.hpp"
#include "aorl/rt/policy.hpp"

namespace aorl::rt {

class PolicyController final : public control::Controller {
 public:
  /// Builds the runtime policy from `model`; throws Error on an invalid model or options.
  explicit PolicyController(const Model& model, const Options& options = {}, std::string name = "rdpg-rt");

  std::string name() const override { return name_; }
  void reset() override { policy_.reset(); }

  /// Converts o_t and a_{t-1} to float32, steps the policy and converts a_t back. Does not allocate.
  void act(const Eigen::Ref<const Eigen::VectorXd>& observation,
           const Eigen::Ref<const Eigen::VectorXd>& previous_action, Eigen::Ref<Eigen::VectorXd> action) override;

  Policy& policy() { return policy_; }
  const Policy& policy() const { return policy_; }

 private:
  Policy policy_;
  std::string name_;
  Eigen::VectorXf observation_, previous_, command_;
};

}  // namespace aorl::rt
