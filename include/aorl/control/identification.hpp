#pragma once
// Identification of the disturbance from telemetry, for the LQG and predictive controllers.
//
// The data is a pseudo-open-loop (POL) series: what the disturbance looked like through the sensor, rebuilt from a
// closed-loop run as POL_t = o_t + DM_t / c (observation plus correction, lambda/D). With the linear noise-free sensor
// it is the disturbance itself; otherwise it carries the sensor noise and the centre-of-gravity gain, as it would on a
// real system. The identification run must use another seed than the evaluation, so that no controller is fitted to
// the realization it is judged on (the CLI uses seed + 1000 by default).
//
// The model of each axis is the sum of
// - vibration modes: second-order resonances found as PSD peaks that stand well above the local background, each a
//   discrete AR(2) x_t = a1 x_{t-1} + a2 x_{t-2} + e_t with poles exp((-zeta +- i sqrt(1 - zeta^2)) 2 pi f_n / rate)
//   (natural frequency f_n, damping ratio zeta); the frequency is refined on the periodogram of the whole series, the
//   damping and the variance are fitted to the peak of the Welch PSD with the window's own broadening modelled, so a
//   pure sinusoid comes out with the smallest damping allowed;
// - a background ("turbulence") AR(p) model, p = 1 or 2, fitted by Yule-Walker to the PSD with the peaks removed;
// - white measurement noise, the PSD's floor over the top 5% of frequencies.

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "aorl/config/scenario.hpp"
#include "aorl/control/closed_loop.hpp"

namespace aorl::control {

/// The pseudo-open-loop series o_t + DM_t / c of a run (rows = frames, columns = axes), lambda/D.
Eigen::MatrixXd pseudo_open_loop(const control::Telemetry& telemetry);

/// Runs `seconds` of closed loop (one episode) with an integrator of loop gain `gain` on `scenario` with `seed`, the
/// identification run of the peer controllers. Throws aorl::Error if the gain is not in (0, stability limit).
control::Telemetry identification_run(const config::Scenario& scenario, double seconds, std::uint64_t seed, double gain);

/// The integrator gain used for identification runs when none is given: half the stability limit of the lag (0.309 at
/// lag 3), safely stable and close to the optimum of the presets.
double default_identification_gain(int lag_frames);

/// A vibration mode: a second-order resonance.
struct Resonance {
  double frequency_hz = 0.0;  ///< Natural frequency f_n, Hz.
  double damping = 0.0;       ///< Damping ratio zeta (dimensionless, 0 < zeta < 1).
  double variance = 0.0;      ///< Stationary variance, (lambda/D)^2.

  /// The AR(2) coefficients a1 = 2 r cos(theta), a2 = -r^2 at `rate_hz`, r = exp(-zeta 2 pi f_n / rate),
  /// theta = sqrt(1 - zeta^2) 2 pi f_n / rate.
  Eigen::Vector2d ar_coefficients(double rate_hz) const;
  /// The innovation variance var(e) that gives `variance`, (lambda/D)^2.
  double innovation_variance(double rate_hz) const;
};

/// An AR(p) model x_t = sum_i a_i x_{t-i} + e_t.
struct ArModel {
  Eigen::VectorXd coefficients;      ///< a_1 .. a_p (dimensionless).
  double innovation_variance = 0.0;  ///< var(e), (lambda/D)^2.
};

/// The identified model of one axis.
struct AxisDisturbanceModel {
  std::vector<Resonance> vibrations;  ///< Strongest first.
  ArModel turbulence;                 ///< The background.
  double noise_variance = 0.0;        ///< White measurement noise, (lambda/D)^2 (at least a small floor).
};

/// The identified model of every axis.
struct DisturbanceModel {
  double rate_hz = 0.0;                    ///< Loop rate, Hz.
  std::vector<AxisDisturbanceModel> axes;  ///< x, y.

  /// The model as JSON (for the result folders).
  nlohmann::json to_json() const;
};

/// Identification settings.
struct IdentificationOptions {
  int max_vibrations = 8;        ///< Vibration modes per axis at most.
  double peak_threshold = 20.0;  ///< A peak must exceed the local background PSD by this factor (13 dB).
  double min_peak_hz = 0.0;      ///< Peaks below this frequency are ignored, Hz (and always the first 3 PSD bins).
  int turbulence_order = 2;      ///< Order p of the background AR model, 1 or 2.
  int segment_length = 4096;     ///< Welch segment length, frames (reduced to a quarter of the series if longer).
  double min_damping = 1e-4;     ///< Smallest damping ratio fitted.
  double max_damping = 0.2;      ///< Largest damping ratio fitted.
  double noise_floor = 1e-6;     ///< The noise variance is at least this fraction of the series' variance.
};

/// Identifies one AxisDisturbanceModel per column of `pol` (lambda/D, at `rate_hz`). Throws aorl::Error for a series
/// shorter than 256 frames or bad options.
DisturbanceModel identify_disturbance(const Eigen::Ref<const Eigen::MatrixXd>& pol, double rate_hz,
                                      const IdentificationOptions& options = {});

/// Yule-Walker AR(p) fit from the autocovariance R(0 .. p) (units^2): solves the Toeplitz system for a, and
/// var(e) = R(0) - a . R(1 .. p).
ArModel yule_walker(const Eigen::Ref<const Eigen::VectorXd>& autocovariance, int order);

}  // namespace aorl::control
