#include "aorl/rl/policy.hpp"

#include <cmath>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "aorl/control/serialize.hpp"
#include "aorl/core/error.hpp"
#include "aorl/rl/checkpoint.hpp"
#include "aorl/rl/rdpg.hpp"

namespace aorl::rl {

RlPolicy::RlPolicy(Actor actor, std::string name, std::unique_ptr<control::Controller> base)
    : actor_(std::move(actor)),
      name_(std::move(name)),
      base_(std::move(base)),
      rows_(actor_->config()) {
  const auto A = static_cast<Eigen::Index>(actor_->config().action_size);
  if (base_ && actor_->config().observation_size <= A) {
    fail("a residual policy's actor reads {} observations, too few for an observation and the base's {} commands",
         actor_->config().observation_size, A);
  }
  if (base_) residual_.emplace(*base_, static_cast<std::size_t>(A));
  observation_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(actor_->config().observation_size));
  input_ = torch::zeros({1, actor_->config().input_size()}, torch::kFloat32);
  reset();
}

std::int64_t RlPolicy::observation_size() const {
  return actor_->config().observation_size - (base_ ? actor_->config().action_size : 0);
}

RlPolicy RlPolicy::load(const std::filesystem::path& path, const torch::Device& device) {
  const auto file = policy_file(path);
  ArchiveHeader header;
  auto archive = open_archive(file, kPolicyKind, kPolicyFormatVersion, "", &header);
  const auto network = NetworkConfig::parse(header.architecture);
  configure_runtime(torch::get_num_threads());
  Actor actor(network);
  load_module(archive, "actor", *actor, file);
  actor->to(device);
  actor->eval();
  std::unique_ptr<control::Controller> base;
  c10::IValue base_json;
  if (archive.try_read(kPolicyBaseKey, base_json)) {
    const std::string where = fmt::format("{} ({})", file.string(), kPolicyBaseKey);
    if (!base_json.isString()) fail("{}: not JSON text", where);
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(base_json.toStringRef());
    } catch (const nlohmann::json::exception& e) {
      fail("{}: {}", where, e.what());
    }
    base = control::controller_from_json(j, where);
  }
  return RlPolicy(actor, "rdpg", std::move(base));
}

void RlPolicy::reset() {
  torch::InferenceMode inference;
  state_ = actor_->lstm->zero_state(1);
  rows_.clear();
  if (residual_) residual_->reset();
}

void RlPolicy::act(const Eigen::Ref<const Eigen::VectorXd>& observation,
                   const Eigen::Ref<const Eigen::VectorXd>& previous_action, Eigen::Ref<Eigen::VectorXd> action) {
  torch::InferenceMode inference;
  if (residual_) {
    // (o_t, b_t) and the correction applied last frame, as control::ResidualEnvironment gives them.
    residual_->next(observation, previous_action);
    observation_ << observation, residual_->command();
    rows_.push(residual_->applied_correction());
  } else {
    observation_ = observation;
    rows_.push(previous_action);
  }
  rows_.write(observation_, input_.data_ptr<float>());
  auto out = actor_->step(input_.to(state_.h.device()), state_).to(torch::kCPU);
  const float* p = out.data_ptr<float>();
  for (std::int64_t i = 0; i < actor_->config().action_size; ++i) action[i] = p[i];
  if (residual_) action += residual_->command();
}

}  // namespace aorl::rl
