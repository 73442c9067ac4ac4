#include "aorl/rt/controller.hpp"

namespace aorl::rt {

PolicyController::PolicyController(const Model& model, const Options& options, std::string name)
    : policy_(model, options),
      name_(std::move(name)),
      observation_(Eigen::VectorXf::Zero(model.observation_size)),
      previous_(Eigen::VectorXf::Zero(model.action_size)),
      command_(Eigen::VectorXf::Zero(model.action_size)) {}

void PolicyController::act(const Eigen::Ref<const Eigen::VectorXd>& observation,
                           const Eigen::Ref<const Eigen::VectorXd>& previous_action,
                           Eigen::Ref<Eigen::VectorXd> action) {
  observation_ = observation.cast<float>();
  previous_ = previous_action.cast<float>();
  policy_.step(observation_.data(), previous_.data(), command_.data());
  action = command_.cast<double>();
}

}  // namespace aorl::rt
