#pragma once
// Data-driven linear predictive control (the empirical-orthogonal-function / Wiener-filter predictor of Guyon & Males
// 2017, for tip/tilt): a least-squares predictor of the pseudo-open-loop disturbance tau frames ahead from its last n
// values, fitted on telemetry with ridge regularisation, and applied through the loop's delay.
//
// Per axis, with p_t = o_t + DM_t / c the pseudo-open-loop value (lambda/D) and tau the lag:
//   p^_{t+tau} = sum_{k<n} w_k p_{t-k}          (the prediction of the disturbance when a_t reaches the corrector)
//   a_t = c p^_{t+tau} - (DM_t + a_{t-tau+1} + ... + a_{t-1})  (so that DM_{t+tau} = c p^_{t+tau})
// The controller knows DM_t and the queued commands from its own applied commands (a_{t-1} is handed to act()), so
// it assumes the corrector is not clipped by its stroke limit.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "aorl/config/scenario.hpp"
#include "aorl/control/controller.hpp"

namespace aorl::control {

/// A linear predictor x^_{t+horizon} = sum_{k<n} w_k x_{t-k}.
struct LinearPredictor {
  Eigen::VectorXd coefficients;     ///< w_0 (newest) .. w_{n-1} (dimensionless).
  int horizon_frames = 1;           ///< Frames ahead.
  double mean = 0.0;                ///< Mean removed before fitting and added back, units of the series.
  double fit_error_variance = 0.0;  ///< Mean squared prediction error on the fitting data, units^2.
  /// Predictors of the same series and horizon from 1, 2, 4, ... (< n) past values (PredictorOptions::startup),
  /// shortest first; empty = none.
  std::vector<LinearPredictor> startup;
};

/// Fitting settings.
struct PredictorOptions {
  int history_frames = 32;  ///< n, past values used.
  /// Ridge lambda relative to the mean diagonal of the normal matrix: (X^T X + lambda tr(X^T X)/n I) w = X^T y.
  double regularization = 1e-6;
  /// Also fit the LinearPredictor::startup predictors, which the predictive controller uses while fewer than n
  /// values have been seen since its reset (the episode start); false = the missing values read as the series' mean
  /// (a transient of about n frames when n is long).
  bool startup = false;
};

/// Fits the predictor of `series` (one axis, units arbitrary) `horizon_frames` ahead by regularised least squares over
/// every window of the series. Throws aorl::Error if the series is shorter than 4 (n + horizon) frames or an option is
/// out of range.
LinearPredictor fit_predictor(const Eigen::Ref<const Eigen::VectorXd>& series, int horizon_frames,
                              const PredictorOptions& options = {});

/// One predictor per column of a pseudo-open-loop series `pol` (lambda/D), each `horizon_frames` ahead.
std::vector<LinearPredictor> fit_predictors(const Eigen::Ref<const Eigen::MatrixXd>& pol, int horizon_frames,
                                            const PredictorOptions& options = {});

/// The predictive controller: one LinearPredictor per axis, horizon = the loop's lag. After a reset, while fewer than
/// n pseudo-open-loop values have been seen, it predicts with the longest startup predictor that has them all, if
/// the predictor has startup predictors.
class PredictiveController final : public Controller {
 public:
  /// `predictors`: one per axis, each with horizon_frames == lag_frames. Throws aorl::Error otherwise.
  PredictiveController(std::vector<LinearPredictor> predictors, int lag_frames);

  std::string name() const override { return "predictive"; }
  void reset() override;
  void act(const Eigen::Ref<const Eigen::VectorXd>& observation, const Eigen::Ref<const Eigen::VectorXd>& previous,
           Eigen::Ref<Eigen::VectorXd> action) override;

  const std::vector<LinearPredictor>& predictors() const { return predictors_; }
  int lag_frames() const { return lag_; }

 private:
  std::vector<LinearPredictor> predictors_;
  int lag_;
  Eigen::MatrixXd history_;    // POL ring, history x axes, lambda/D
  Eigen::MatrixXd queued_;     // the last lag-1 applied commands (ring), (lag-1) x axes, rad RMS
  Eigen::VectorXd committed_;  // sum of every applied command = DM_{t+lag-1}, rad RMS
  std::size_t frame_ = 0;
};

/// Fits the predictive controller of `scenario`: an identification run of `seconds` on `seed` with an integrator of
/// loop gain `gain` (0: default_identification_gain), one predictor per axis of its pseudo-open loop, lag frames ahead.
PredictiveController fit_predictive(const config::Scenario& scenario, double seconds, std::uint64_t seed,
                                    const PredictorOptions& options = {}, double gain = 0.0);

}  // namespace aorl::control
