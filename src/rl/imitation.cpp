// The learner's supervised parts: the actor pre-training toward a teacher (the integrator a_t = g (pi/2) o_t, or the
// stored commands or labels of the predictive controller's episodes), DAgger's rounds, and the behaviour-cloning
// target of the actor loss. The RL algorithm itself is in rdpg.cpp.

#include <algorithm>
#include <optional>
#include <vector>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "aorl/core/error.hpp"
#include "aorl/core/units.hpp"
#include "aorl/rl/rdpg.hpp"
#include "rdpg_detail.hpp"

namespace aorl::rl {

namespace {

// `commands` clamped inside the reach of the actor's tanh output (+-action_limit): the supervised targets.
torch::Tensor within_reach(const torch::Tensor& commands, double action_limit) {
  const double limit = 0.99 * action_limit;
  return commands.clamp(-limit, limit);
}

}  // namespace

std::optional<double> Rdpg::supervised_steps(std::int64_t steps, double lr, const char* what,
                                             const std::function<bool()>& stop_requested) {
  // A stop puts the actor and the replay's sampler back as they were, so that the resumed run does these steps from
  // the start exactly as an uninterrupted run does (the optimizer is fresh each time, so nothing else is lost).
  std::vector<torch::Tensor> actor_before;
  for (const auto& p : actor->parameters()) actor_before.push_back(p.detach().clone());
  const Rng sampler_before = replay_rng;
  torch::optim::Adam optimizer(actor->parameters(), torch::optim::AdamOptions(lr));
  double mse = 0.0, mse_sum = 0.0;
  const std::int64_t report_every = std::max<std::int64_t>(1000, steps / 10);  // progress
  for (std::int64_t j = 1; j <= steps; ++j) {
    if (stop_requested && stop_requested()) {
      torch::NoGradGuard no_grad;
      auto params = actor->parameters();
      for (std::size_t i = 0; i < params.size(); ++i) params[i].copy_(actor_before[i]);
      replay_rng = sampler_before;
      spdlog::info("rdpg: {} stopped on request after {} of {} steps (a resumed run does them from the start)", what,
                   j - 1, steps);
      return std::nullopt;
    }
    mse = pretrain_step(sample(), optimizer);
    mse_sum += mse;
    if (j % report_every == 0 && j < steps) spdlog::info("rdpg: {} {}/{} steps, MSE {:.3g} rad^2", what, j, steps, mse);
  }
  hard_update(*target_actor, *actor);
  return steps > 0 ? mse_sum / static_cast<double>(steps) : 0.0;
}

bool Rdpg::pretrain_actor(const std::function<bool()>& stop_requested) {
  const auto mse = supervised_steps(config.pretrain_steps, config.pretrain_lr, "pre-training", stop_requested);
  if (!mse) return false;
  set_reference_actor();
  counters.pretrained = true;
  const std::string whom = teacher ? fmt::format("the {} controller", teacher->name())
                                   : fmt::format("the integrator (g = {:.3g})", config.integrator_gain);
  spdlog::info("rdpg: actor pre-trained to {} in {} steps, mean MSE over them {:.3g} rad^2", whom,
               config.pretrain_steps, *mse);
  return true;
}

torch::Tensor Rdpg::supervised_target(const SequenceBatch& batch, const torch::Tensor& inputs) const {
  return !teacher ? integrator_command(inputs)
                  : within_reach(config.dagger ? batch.labels : batch.actions, network.action_limit);
}

double Rdpg::pretrain_step(const SequenceBatch& batch, torch::optim::Optimizer& optimizer) {
  const auto l = batch.actions.size(0);
  const auto inputs = batch.inputs.narrow(0, 0, l);
  auto state = detail::initial_state(actor->lstm, batch, config.initial_state, batch.actor_state);
  auto pi = actor->forward(inputs, state);
  auto target = supervised_target(batch, inputs);
  auto loss = ((pi - target).pow(2) * batch.mask).sum() / (batch.mask.sum() * network.action_size);
  optimizer.zero_grad();
  loss.backward();
  optimizer.step();
  return loss.item<double>();
}

torch::Tensor Rdpg::behaviour_command(const torch::Tensor& inputs, const SequenceBatch& batch) {
  if (config.bc_target == BcTarget::kIntegrator) return integrator_command(inputs);
  if (!reference_actor) {
    fail("rdpg.bc_target = \"initial_actor\": no initial actor yet (it is set when the pre-training ends or from "
         "init_policy)");
  }
  torch::NoGradGuard no_grad;
  auto state = detail::initial_state(reference_actor->lstm, batch, config.initial_state, batch.actor_state);
  return reference_actor->forward(inputs, state);
}

void Rdpg::set_reference_actor() {
  if (config.bc_target != BcTarget::kInitialActor) return;
  reference_actor = Actor(network);
  reference_actor->to(device);
  hard_update(*reference_actor, *actor);
  for (auto& p : reference_actor->parameters()) p.set_requires_grad(false);
}

torch::Tensor Rdpg::base_command(const torch::Tensor& inputs) const {
  // The ResidualEnvironment's observation ends with b_t.
  return observed(inputs, network.observation_size - network.action_size, network.action_size);
}

torch::Tensor Rdpg::observed(const torch::Tensor& inputs, std::int64_t first, std::int64_t count) const {
  return inputs.narrow(2, first, count);
}

torch::Tensor Rdpg::integrator_command(const torch::Tensor& inputs) const {
  return within_reach(config.integrator_gain * units::kRadPerLambdaD * observed(inputs, 0, network.action_size),
                      network.action_limit);
}

}  // namespace aorl::rl
