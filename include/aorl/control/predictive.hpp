#pragma once
// Data-driven linear predictive control (the empirical-orthogonal-function / Wiener-filter predictor of Guyon & Males
// 2017, for tip/tilt): a least-squares predictor of the pseudo-open-loop disturbance tau frames ahead from its last n
// values, and optionally from exponential averages of all of its past, fitted on telemetry with ridge
// regularisation, and applied through the loop's delay.
//
// Per axis, with p_t = o_t + DM_t / c the pseudo-open-loop value (lambda/D) and tau the lag:
//   p^_{t+tau} = sum_{k<n} w_k p_{t-k} + sum_j v_j m_{j,t}  (the prediction of the disturbance when a_t reaches the
//                                                            corrector; m_j: ExponentialAverages, none by default)
//   a_t = c p^_{t+tau} - (DM_t + a_{t-tau+1} + ... + a_{t-1})  (so that DM_{t+tau} = c p^_{t+tau})
// The controller knows DM_t and the queued commands from its own applied commands (a_{t-1} is handed to act()), so
// it assumes the corrector is not clipped by its stroke limit.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "aorl/config/scenario.hpp"
#include "aorl/control/controller.hpp"

namespace aorl::control {

/// Bias-corrected exponentially weighted averages of a series since its start (the episode start), one per time
/// constant tau_j (frames), of the values pushed: with alpha = 1 / tau,
///   s_t = s_{t-1} + alpha (x_t - s_{t-1}),  w_t = w_{t-1} + alpha (1 - w_{t-1}),  s_{-1} = w_{-1} = 0,
///   m_t = s_t / w_t
/// (rl::InputMemory's definition): a weighted mean of the values seen whose weights fall by e over tau frames, x_0
/// itself at the first frame. They carry the slow part of a series over thousands of frames in a few numbers.
class ExponentialAverages {
 public:
  /// Throws aorl::Error for a time constant below 1 frame.
  explicit ExponentialAverages(std::vector<double> time_constants_frames = {});
  void reset();
  void push(double x);
  std::size_t size() const { return alpha_.size(); }
  /// m_{j,t}, after at least one push (0 before).
  double value(std::size_t j) const { return weight_[j] > 0.0 ? sum_[j] / weight_[j] : 0.0; }

 private:
  std::vector<double> alpha_, sum_, weight_;
};

/// The averages of a predictor count as settled after this many of their longest time constant: its fit uses the
/// frames after that, and its settling predictors (LinearPredictor::settling) stand in before it.
inline constexpr double kSettleTimeConstants = 6.0;

/// A linear predictor x^_{t+horizon} = mean + sum_{k<n} w_k (x_{t-k} - mean) + sum_j v_j m_{j,t}, m_j the
/// ExponentialAverages of x - mean with the time constants average_frames.
struct LinearPredictor {
  Eigen::VectorXd coefficients;        ///< w_0 (newest) .. w_{n-1}, then v_j per average (dimensionless).
  std::vector<double> average_frames;  ///< Time constants of the averages, frames, ascending; empty = none.
  int horizon_frames = 1;              ///< Frames ahead.
  double mean = 0.0;                   ///< Mean removed before fitting and added back, units of the series.
  double fit_error_variance = 0.0;     ///< Mean squared prediction error on the fitting data, units^2.
  /// Predictors of the same series and horizon from 1, 2, 4, ... (< n) past values (PredictorOptions::startup),
  /// shortest first; empty = none.
  std::vector<LinearPredictor> startup;
  /// With averages: the predictors with the same n and the first 0, 1, .., A-1 of the averages, for the frames
  /// before settle_frames() after a reset (the longer averages are not settled then; the predictor itself, fitted on
  /// settled ones, would be far off: 1.06 lambda/D over the first 5 s of the power law).
  std::vector<LinearPredictor> settling;

  /// Frames after which the averages are settled: kSettleTimeConstants x the longest time constant, 0 without.
  Eigen::Index settle_frames() const;
  /// n, the past values used (the coefficients less the averages').
  Eigen::Index history() const { return coefficients.size() - static_cast<Eigen::Index>(average_frames.size()); }
};

/// Ridge regularisation for predictors with exponential averages: they are nearly collinear, and the 1e-6 that steadies
/// a long history of past values cost them 1.3 points on the power law (0.1698 against 0.1671 lambda/D over 60 s,
/// benchmarks/RESULTS.md). The CLI fits predictors with averages with it.
inline constexpr double kAveragesRegularization = 1e-9;

/// Fitting settings.
struct PredictorOptions {
  int history_frames = 32;  ///< n, past values used.
  /// Ridge lambda relative to the mean diagonal of the normal matrix: (X^T X + lambda tr(X^T X)/n I) w = X^T y.
  double regularization = 1e-6;
  /// Also fit the LinearPredictor::startup predictors, which the predictive controller uses while fewer than n
  /// values have been seen since its reset (the episode start); false = the missing values read as the series' mean
  /// (a transient of about n frames when n is long).
  bool startup = false;
  /// Time constants (frames, >= 1) of exponential averages of the whole past used beside the n past values
  /// (ExponentialAverages): a dozen of them between 10 and 1000 frames carry what a 1000-frame history does on the
  /// power law (benchmarks/RESULTS.md). Empty = none. The fit uses the frames after they are settled (settle_frames);
  /// settling predictors stand in before.
  std::vector<double> average_frames = {};
};

/// Fits the predictor of `series` (one axis, units arbitrary) `horizon_frames` ahead by regularised least squares over
/// every window of the series (the averages run from the series' start). Throws aorl::Error if the series is shorter
/// than 4 (n + horizon) frames or an option is out of range.
LinearPredictor fit_predictor(const Eigen::Ref<const Eigen::VectorXd>& series, int horizon_frames,
                              const PredictorOptions& options = {});

/// One predictor per column of a pseudo-open-loop series `pol` (lambda/D), each `horizon_frames` ahead.
std::vector<LinearPredictor> fit_predictors(const Eigen::Ref<const Eigen::MatrixXd>& pol, int horizon_frames,
                                            const PredictorOptions& options = {});

/// The predictive controller: one LinearPredictor per axis, horizon = the loop's lag. After a reset, while fewer than
/// n pseudo-open-loop values have been seen, it predicts with the longest startup predictor that has them all, if
/// the predictor has startup predictors. The averages run from the reset on.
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
  Eigen::MatrixXd history_;                    // POL ring, history x axes, lambda/D
  Eigen::MatrixXd queued_;                     // the last lag-1 applied commands (ring), (lag-1) x axes, rad RMS
  Eigen::VectorXd committed_;                  // sum of every applied command = DM_{t+lag-1}, rad RMS
  std::vector<ExponentialAverages> averages_;  // per axis, of the POL less the predictor's mean
  std::size_t frame_ = 0;
};

/// Fits the predictive controller of `scenario`: an identification run of `seconds` on `seed` with an integrator of
/// loop gain `gain` (0: default_identification_gain), one predictor per axis of its pseudo-open loop, lag frames ahead.
PredictiveController fit_predictive(const config::Scenario& scenario, double seconds, std::uint64_t seed,
                                    const PredictorOptions& options = {}, double gain = 0.0);

}  // namespace aorl::control
