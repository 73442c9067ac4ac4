#pragma once
// The lowest residual any causal controller can reach: the tau-step prediction error of the disturbance.
//
// With DM_t = DM_{t-1} + a_{t-tau} and a_t computed from o_t, the correction in place at frame t was decided with the
// observations up to frame t - tau only, so the best a controller can do is DM_t / c = E[d_t | d_{t-tau}, d_{t-tau-1},
// ...]: the residual's floor is the error of predicting the disturbance tau frames ahead. For a Gaussian stationary
// process the conditional mean is linear, and the error of the best predictor from the infinite past follows from the
// spectral factorisation (Kolmogorov-Szegő and Wold):
//
//   x_t = sum_k psi_k e_{t-k},   var(e) = exp((1/2pi) int log S(omega) domega),   error = var(e) sum_{k<tau} psi_k^2
//
// with S the discrete-time spectral density (variance = (1/2pi) int S domega) and psi_0 = 1. Sinusoidal vibrations
// (line spectra) are perfectly predictable from an infinite past and contribute nothing. Sensor noise of variance
// sigma^2 is white: the best predictor of d_t from the noisy past y = d + n is that of y_t, so the bound is the
// tau-step error of S_d + sigma^2 less sigma^2.
//
// Not modelled: the optics sensor's centre-of-gravity gain and nonlinearity (the bound assumes the controller sees the
// residual itself plus noise), the corrector's stroke and command limits, and the start of an episode (the bound is
// stationary: an infinitely long past).

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "aorl/config/scenario.hpp"

namespace aorl::analysis {

/// The Wold decomposition of a regular stationary process x_t = sum_k psi_k e_{t-k}.
struct SpectralFactor {
  double variance = 0.0;             ///< Variance of the process, (1/2pi) int S domega, units^2.
  double innovation_variance = 0.0;  ///< var(e), the one-step prediction error exp((1/2pi) int log S), units^2.
  Eigen::VectorXd wold;              ///< psi_0 .. psi_{terms-1}, psi_0 = 1 (dimensionless).
  Eigen::VectorXd cepstrum;          ///< c_k = (1/2pi) int log S(omega) e^{i k omega} domega, k = 0 .. M-1.
};

/// Spectral factorisation by the cepstrum. `spectrum` is the discrete-time spectral density S(omega_k) at
/// omega_k = 2 pi k / M, k = 0 .. M-1 (two-sided, S(omega_k) = S(omega_{M-k}), variance = mean of the samples,
/// units^2), every value positive and finite; M should be large against the memory of the process (the cepstrum is
/// aliased with period M). `terms` >= 1 Wold coefficients are returned, by psi_n = (1/n) sum_{k=1..n} k c_k psi_{n-k}.
/// Throws aorl::Error on an empty spectrum or a value that is not positive and finite.
SpectralFactor spectral_factor(const Eigen::Ref<const Eigen::VectorXd>& spectrum, int terms);

/// The error variance of the best `horizon_frames`-step predictor from the infinite past,
/// innovation_variance * sum_{k < horizon} psi_k^2 (units^2). Needs factor.wold.size() >= horizon_frames >= 1.
double prediction_error_variance(const SpectralFactor& factor, int horizon_frames);

/// The autocovariance R(0 .. lags-1) of the process with two-sided spectrum samples `spectrum` (as above), units^2.
Eigen::VectorXd autocovariance_from_spectrum(const Eigen::Ref<const Eigen::VectorXd>& spectrum, int lags);

/// The error variance of the best linear predictor of x_{t+horizon} from the `memory_frames` values x_t ..
/// x_{t-memory+1} of a process with autocovariance `signal` (R(0 .. memory+horizon-1) at least), observed with white
/// noise of variance `noise_variance` (units^2): R(0) - r^T (T + noise I)^{-1} r with T the Toeplitz matrix of R and
/// r_i = R(horizon + i). For a Gaussian process no controller that remembers only `memory_frames` observations does
/// better. A tiny ridge (1e-12 R(0)) keeps the solve defined for perfectly predictable (line) spectra.
double finite_memory_prediction_error(const Eigen::Ref<const Eigen::VectorXd>& signal, double noise_variance,
                                      int horizon_frames, int memory_frames);

/// The error variance of the best predictor from the infinite past when the prediction is shown at a random lag:
/// horizon lag_min + i with probability probabilities[i], the lag unknown when the prediction is made (it is drawn
/// after). The best prediction is then P = sum_i q_i E[x_{t+lag_min+i} | past], and with the Wold coefficients psi
///
///   error = var(e) [ sum_i q_i sum_{k < lag_min+i} psi_k^2 + sum_{k >= 0} Var_q(psi_{lag_min+i+k}) ],
///
/// the q-weighted fixed-lag errors plus the spread of the predictions between the lags. One probability is the
/// fixed-lag prediction_error_variance. Needs factor.wold.size() > lag_min + probabilities.size(); the second sum runs
/// over the Wold coefficients given (it converges as the coefficients' differences decay).
double mixture_prediction_error_variance(const SpectralFactor& factor, int lag_min_frames,
                                         const std::vector<double>& probabilities);

/// The finite-memory version of the mixture: the predictor w^T (x_t .. x_{t-memory+1}) minimising
/// sum_i q_i E[(x_{t+lag_min+i} - w^T x)^2] is T^{-1} rbar with rbar = sum_i q_i r(lag_min + i), and the error is
/// R(0) - rbar^T (T + noise I)^{-1} rbar. `signal` needs R(0 .. memory + lag_min + probabilities.size() - 1).
double finite_memory_mixture_error(const Eigen::Ref<const Eigen::VectorXd>& signal, double noise_variance,
                                   int lag_min_frames, const std::vector<double>& probabilities, int memory_frames);

/// The closed form for the AR(1) process x_t = phi x_{t-1} + e_t, |phi| < 1: the tau-step prediction error
/// var(e) (1 - phi^{2 tau}) / (1 - phi^2), units^2.
double ar1_prediction_error_variance(double phi, double innovation_variance, int horizon_frames);

/// How a scenario's bound is computed.
struct BoundOptions {
  int grid_points = 1 << 16;  ///< M, frequencies of the two-sided spectral grid (a power of two is fastest).
  /// Zero bands of the continuous spectrum (the power law's cut below f_min) are raised to this fraction of the
  /// spectrum's largest value. A spectrum that is zero on a band makes the log integral diverge: the process is then
  /// singular, predictable without error from an infinite past, but only by filters of unbounded length and gain, so
  /// the floor turns the formal zero into the bound of a very long but finite memory (see docs/controllers.md for the
  /// sensitivity: at 1e-6 the power-law bound is within 2% of the exact finite-memory bound for 1000 frames).
  double psd_floor = 1e-6;
  /// Memories (frames) for which the exact finite-memory bound is also computed (no floor needed there).
  std::vector<int> memories_frames{10, 100, 1000};
  /// For sources without an analytic spectrum (varying vibration, replay): frames of open-loop disturbance whose
  /// Welch PSD (segments of 8192 frames) stands in for the model, and the seed of that realization.
  int estimate_frames = 1 << 18;
  std::uint64_t estimate_seed = 1;
};

/// The bound on one axis.
struct AxisBound {
  double variance = 0.0;             ///< Disturbance variance, (lambda/D)^2 (lines included).
  double line_variance = 0.0;        ///< Of the sinusoidal lines (perfectly predictable), (lambda/D)^2.
  double innovation_variance = 0.0;  ///< One-step prediction error of the observed signal, (lambda/D)^2.
  double error_variance = 0.0;       ///< The tau-step bound on the residual variance, (lambda/D)^2.
  std::vector<double> finite_memory_error_variance;  ///< One per BoundOptions::memories_frames, (lambda/D)^2.
  Eigen::VectorXd disturbance_psd;  ///< One-sided PSD of the continuous part, (lambda/D)^2/Hz, on frequency_hz.
  Eigen::VectorXd residual_psd;     ///< One-sided PSD of the optimal predictor's residual, (lambda/D)^2/Hz.
};

/// The bound of a scenario and, on the same spectral model, the optimal integrator.
struct ScenarioBound {
  std::string scenario;                   ///< Scenario name.
  std::string method;                     ///< "model" (analytic spectra) or "estimated" (Welch PSD of a long run).
  int horizon_frames = 0;                 ///< tau, the loop's lag (the shortest one when it jitters).
  int lag_jitter_frames = 0;              ///< J: each command's lag in tau .. tau + J (loop.lag_jitter_frames).
  std::vector<double> shown_lag_probabilities;  ///< q_i of a frame showing lag tau + i (shown_lag_probabilities).
  bool residual_psd_computed = true;      ///< False with a jittering lag: the axes' residual_psd are then empty.
  std::string integrator_method;          ///< "model" (exact on the spectral model) or "simulated" (jittering lag).
  double rate_hz = 0.0;                   ///< Loop rate, Hz.
  double noise_rms = 0.0;                 ///< Sensor noise per axis, lambda/D.
  double psd_floor = 0.0;                 ///< BoundOptions::psd_floor used.
  std::vector<AxisBound> axes;            ///< x, y.
  double bound_rms = 0.0;                 ///< sqrt(sum over axes of error_variance), lambda/D.
  std::vector<int> memories_frames;       ///< As in BoundOptions, less those longer than the spectral grid allows.
  std::vector<double> finite_memory_rms;  ///< Total RMS of the finite-memory bound, one per memory, lambda/D.
  double integrator_gain = 0.0;           ///< The integrator gain with the lowest stationary RMS on this model.
  double integrator_rms = 0.0;            ///< Its RMS, sum |E(f)|^2 S(f) over frequencies and axes, lambda/D.
  double integrator_seconds = 0.0;        ///< "simulated": closed-loop seconds of the gain search, s.
  Eigen::VectorXd frequency_hz;           ///< 0 .. rate/2 (M/2 + 1 points), Hz.
};

/// Computes the bound of `scenario` (horizon = loop.lag_frames). Disturbance models: vibrations are lines of variance
/// a^2/2; the power law is the density |f|^index for |f| >= f_min (zero below, then floored), scaled to rms^2 per
/// axis; the varying vibration and replay have no stationary model and switch the whole scenario to "estimated": the
/// result is then the bound of a Gaussian stationary process with the same PSD, which a process that is neither (the
/// varying vibration is deterministic within each segment) can beat.
/// With loop.lag_jitter_frames = J > 0 (each command's lag drawn in tau .. tau + J, the bench's delay) the bound is
/// that of the lag mixture (mixture_prediction_error_variance with shown_lag_probabilities; finite memories by
/// finite_memory_mixture_error; a line of variance v leaves v (1 - sum_{j,m} q_j q_m cos(omega (j - m))), the spread
/// of its values between the lags): it lets the controller know the past disturbance itself, which a real one has to
/// infer from observations of unknown delay, so it is a floor, not necessarily reachable. No residual PSD is computed
/// then, and the integrator, no longer a time-invariant loop, is tuned by simulation (control::tune_integrator on
/// estimate_frames frames of the scenario, seed estimate_seed; its true residual RMS).
/// Throws aorl::Error for a scenario it cannot bound (no disturbance at all is fine: the bound is zero), and for a
/// jittering lag that holds over several commands (loop.lag_jitter_dwell_frames > 1: the controller could then learn
/// the lag from the past, which the mixture bound does not cover).
ScenarioBound scenario_bound(const config::Scenario& scenario, const BoundOptions& options = {});

/// The scalars of a bound as JSON: bound_rms (and _x, _y), integrator_rms, integrator_gain, reduction_percent
/// (100 (1 - bound / integrator)), horizon_frames, method, psd_floor, noise_rms, finite_memory [{memory_frames, rms}],
/// axes [{variance, line_variance, innovation_variance, error_variance}]; lambda/D and (lambda/D)^2.
nlohmann::json to_json(const ScenarioBound& bound);

/// The bound's residual PSD and the continuous disturbance PSD of one axis, resampled (linearly) at `frequency_hz`,
/// (lambda/D)^2/Hz. Columns: residual_psd (NaN where bound.residual_psd_computed is false), disturbance_psd.
Eigen::MatrixXd resample_psd(const ScenarioBound& bound, std::size_t axis,
                             const Eigen::Ref<const Eigen::VectorXd>& frequency_hz);

}  // namespace aorl::analysis
