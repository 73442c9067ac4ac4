#pragma once
// The one controller contract: integrator, LQG, predictive and RL policies all implement it, so they swap freely and
// run on the same disturbance realization.

#include <string>

#include <Eigen/Core>

namespace aorl::control {

class Controller {
 public:
  virtual ~Controller() = default;

  /// Name for reports, e.g. "integrator".
  virtual std::string name() const = 0;

  /// Clears any memory at the start of an episode.
  virtual void reset() = 0;

  /// Computes the incremental command a_t (action units) from o_t and a_{t-1}. Must not allocate.
  virtual void act(const Eigen::Ref<const Eigen::VectorXd>& observation,
                   const Eigen::Ref<const Eigen::VectorXd>& previous_action, Eigen::Ref<Eigen::VectorXd> action) = 0;
};

}  // namespace aorl::control
