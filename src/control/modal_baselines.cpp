#include "aorl/control/modal_baselines.hpp"

#include <algorithm>

#include "aorl/control/integrator.hpp"
#include "aorl/core/error.hpp"
#include "aorl/loop/highorder_env.hpp"

namespace aorl::control {

ModalBaselines::ModalBaselines(loop::HighOrderEnvironment& env, const ModalBaselineOptions& options)
    : env_(env),
      options_(options),
      basis_(env.interaction_matrix(), options.threshold,
             options.slave_below > 0.0
                 ? slaving_matrix(env.interaction_matrix(), env.scenario().dm->actuators_across, options.slave_below)
                 : Eigen::MatrixXd()) {
  if (!(options.leak >= 0.0 && options.leak < 1.0)) fail("modal baselines: leak {} must be in [0, 1)", options.leak);
  if (!(options.weak_leak >= 0.0 && options.weak_leak < 1.0)) {
    fail("modal baselines: weak_leak {} must be in [0, 1)", options.weak_leak);
  }
  if (!(options.weak_mode >= 0.0 && options.weak_mode < 1.0)) {
    fail("modal baselines: weak_mode {} must be in [0, 1)", options.weak_mode);
  }
  if (!(options.gain > 0.0)) fail("modal baselines: gain {} must be positive", options.gain);
  if (!(options.max_modal_gain > 0.0)) {
    fail("modal baselines: max_modal_gain {} must be positive", options.max_modal_gain);
  }
  if (!(options.ridge >= 0.0)) fail("modal baselines: ridge {} must be non-negative", options.ridge);
  if (options.history_frames < 1) fail("modal baselines: history_frames {} must be at least 1", options.history_frames);
  if (options.fit_frames <= static_cast<std::size_t>(options.history_frames + env.scenario().loop.lag_frames)) {
    fail("modal baselines: fit_frames {} is too short for {} past values and a lag of {} frames", options.fit_frames,
         options.history_frames, env.scenario().loop.lag_frames);
  }
}

Eigen::VectorXd ModalBaselines::leaks() const {
  Eigen::VectorXd leaks = Eigen::VectorXd::Constant(basis_.modes(), options_.leak);
  const Eigen::VectorXd& s = basis_.singular_values();
  for (Eigen::Index m = 0; m < s.size(); ++m) {
    if (s[m] < options_.weak_mode * s[0]) leaks[m] = std::max(options_.leak, options_.weak_leak);
  }
  return leaks;
}

const Eigen::MatrixXd& ModalBaselines::pseudo_open_loop() {
  if (pol_.size() == 0) {
    ModalIntegrator integrator(basis_, Eigen::VectorXd::Constant(1, options_.gain), leaks());
    pol_ = record_pseudo_open_loop(env_, integrator, basis_, options_.fit_seed, options_.fit_frames);
  }
  return pol_;
}

std::unique_ptr<Controller> ModalBaselines::make(const std::string& name) {
  const int lag = env_.scenario().loop.lag_frames;
  if (name == "none") return std::make_unique<OpenLoop>();
  if (name == "integrator") {
    return std::make_unique<ModalIntegrator>(basis_, Eigen::VectorXd::Constant(1, options_.gain), leaks());
  }
  if (name == "modal-gains") {
    modal_gains_ = optimal_modal_gains(pseudo_open_loop(), lag, options_.max_modal_gain);
    return std::make_unique<ModalIntegrator>(basis_, modal_gains_, leaks());
  }
  if (name == "predictive") {
    return std::make_unique<ModalPredictiveController>(
        basis_, fit_modal_predictors(pseudo_open_loop(), lag, options_.history_frames, options_.ridge), lag);
  }
  fail("no high-order baseline '{}' (the baselines: none, integrator, modal-gains, predictive)", name);
}

}  // namespace aorl::control
