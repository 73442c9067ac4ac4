#pragma once
// A trained RL policy as an aorl::control::Controller, so that it runs and is evaluated exactly like the integrator.
// act() runs the actor's LSTM one step on (o_t, a_{t-1}) (and the older commands it keeps, with a command history
// k > 1); reset() zeroes its memory and those commands. This LibTorch implementation
// allocates small tensors on every call (about 20 us per step on one core); the torch-free runtime is the one for
// real-time use.
// A residual policy (RdpgConfig::residual) carries its base controller: act() returns the base's command b_t plus the
// actor's correction, the actor reading (o_t, b_t) and the previous correction (the applied command minus b_{t-1}),
// as control::ResidualEnvironment hands them to the learner.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "aorl/control/controller.hpp"
#include "aorl/control/residual_env.hpp"
#include "aorl/loop/environment.hpp"
#include "aorl/rl/evaluation.hpp"
#include "aorl/rl/networks.hpp"

namespace aorl::rl {

class RlPolicy final : public control::Controller {
 public:
  /// Wraps `actor` (shared, not copied); acting runs on the actor's device. With a `base` the policy is residual: the
  /// actor's observations are the environment's followed by the base's command.
  explicit RlPolicy(Actor actor, std::string name = "rdpg", std::unique_ptr<control::Controller> base = nullptr);

  /// Loads a policy directory (dir/policy.pt) or a policy file onto `device`. Throws aorl::Error if the file is
  /// missing, truncated, of another kind or format version, or inconsistent with its declared architecture.
  static RlPolicy load(const std::filesystem::path& path, const torch::Device& device = torch::kCPU);

  std::string name() const override { return name_; }
  void reset() override;
  void act(const Eigen::Ref<const Eigen::VectorXd>& observation,
           const Eigen::Ref<const Eigen::VectorXd>& previous_action, Eigen::Ref<Eigen::VectorXd> action) override;

  const NetworkConfig& network() const { return actor_->config(); }
  Actor& actor() { return actor_; }
  /// The base controller of a residual policy, else null.
  const control::Controller* base() const { return base_.get(); }
  /// Observations the policy reads from its environment (the actor's, less the base's command of a residual policy).
  std::int64_t observation_size() const;

 private:
  Actor actor_;
  std::string name_;
  std::unique_ptr<control::Controller> base_;
  std::optional<control::ResidualBase> residual_;  // over *base_, for a residual policy
  Eigen::VectorXd observation_;                 // the actor's observation: o_t, then b_t for a residual policy
  LstmState state_;
  InputRows rows_;
  torch::Tensor input_;  // [1, obs + k act], CPU float
};

}  // namespace aorl::rl
