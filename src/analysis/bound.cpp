#include "aorl/analysis/bound.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>

#include <Eigen/Cholesky>
#include <unsupported/Eigen/FFT>

#include "aorl/control/integrator.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/random.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/loop/delay.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::analysis {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

/// One sinusoidal line of a scenario: its normalised frequency omega (rad/frame) and variance a^2/2.
struct Line {
  double omega = 0.0;
  double variance = 0.0;
};

/// The discrete-time spectral model of one axis: a continuous part on the two-sided grid, lines, white noise.
struct AxisModel {
  Eigen::VectorXd continuous;  // S(omega_k), k = 0 .. M-1, (lambda/D)^2 per unit of normalised frequency
  std::vector<Line> lines;
  double noise_variance = 0.0;
};

/// Minimum of f over a coarse then a fine gain grid inside (0, limit).
template <typename F>
std::pair<double, double> minimise_gain(F&& error, double limit) {
  double best_gain = 0.0;
  double best = std::numeric_limits<double>::infinity();
  auto consider = [&](double g) {
    if (!(g > 0.0 && g < limit)) return;
    const double e = error(g);
    if (e < best) {
      best = e;
      best_gain = g;
    }
  };
  for (double g = 0.01; g < limit; g += 0.01) consider(g);
  const double centre = best_gain;
  for (int j = -40; j <= 40; ++j) consider(centre + 0.00025 * j);
  return {best_gain, best};
}

/// The stationary residual variance of the integrator on one axis model, for any gain: the continuous part and the
/// noise as sums over the grid (half of it, by symmetry), the lines exactly.
class IntegratorError {
 public:
  IntegratorError(const AxisModel& axis, int lag) : axis_(axis), lag_(lag) {
    const Eigen::Index m = axis.continuous.size();
    if (axis.continuous.maxCoeff() > 0.0 || axis.noise_variance > 0.0) {
      for (Eigen::Index k = 0; k <= m / 2; ++k) {
        const double omega = kTwoPi * static_cast<double>(k) / static_cast<double>(m);
        const double weight = (k == 0 || 2 * k == m) ? 1.0 : 2.0;
        one_minus_.push_back(1.0 - std::polar(1.0, -omega));
        delay_.push_back(std::polar(1.0, -omega * lag));
        signal_.push_back(weight * axis.continuous[k] / static_cast<double>(m));
        noise_.push_back(weight * axis.noise_variance / static_cast<double>(m));
      }
    }
  }

  double operator()(double gain) const {
    double e = 0.0;
    for (std::size_t k = 0; k < one_minus_.size(); ++k) {
      const std::complex<double> rejection = one_minus_[k] / (one_minus_[k] + gain * delay_[k]);
      e += signal_[k] * std::norm(rejection) + noise_[k] * std::norm(1.0 - rejection);
    }
    for (const Line& line : axis_.lines) {
      const std::complex<double> one_minus = 1.0 - std::polar(1.0, -line.omega);
      e += line.variance * std::norm(one_minus / (one_minus + gain * std::polar(1.0, -line.omega * lag_)));
    }
    return e;
  }

 private:
  const AxisModel& axis_;
  int lag_;
  std::vector<std::complex<double>> one_minus_, delay_;
  std::vector<double> signal_, noise_;
};

bool same_model(const AxisModel& a, const AxisModel& b) {
  if (a.noise_variance != b.noise_variance || a.lines.size() != b.lines.size() || a.continuous != b.continuous) {
    return false;
  }
  for (std::size_t i = 0; i < a.lines.size(); ++i) {
    if (a.lines[i].omega != b.lines[i].omega || a.lines[i].variance != b.lines[i].variance) return false;
  }
  return true;
}

/// One-sided PSD per Hz from a two-sided discrete-time density on M points: 2 S / rate except at DC and Nyquist.
Eigen::VectorXd one_sided(const Eigen::VectorXd& two_sided, double rate_hz) {
  const Eigen::Index m = two_sided.size();
  const Eigen::Index bins = m / 2 + 1;
  Eigen::VectorXd p = 2.0 * two_sided.head(bins) / rate_hz;
  p[0] *= 0.5;
  if (m % 2 == 0) p[bins - 1] *= 0.5;
  return p;
}

/// The optimal tau-step residual's one-sided PSD: sigma^2 |Psi|^2 - 2 s_n^2 Re(Psi / H) + s_n^2, with
/// Psi = sum_{k<tau} psi_k z^-k and H = exp(sum_{k>=1} c_k z^-k) the normalised minimum-phase factor.
Eigen::VectorXd optimal_residual_psd(const SpectralFactor& factor, double noise_variance, int tau, double rate_hz) {
  const Eigen::Index m = factor.cepstrum.size();
  std::vector<std::complex<double>> causal(static_cast<std::size_t>(m), 0.0);
  for (Eigen::Index k = 1; k < m / 2; ++k) causal[static_cast<std::size_t>(k)] = factor.cepstrum[k];
  causal[static_cast<std::size_t>(m / 2)] = 0.5 * factor.cepstrum[m / 2];
  Eigen::FFT<double> fft;
  std::vector<std::complex<double>> log_h;
  fft.fwd(log_h, causal);
  Eigen::VectorXd residual(m);
  for (Eigen::Index k = 0; k < m; ++k) {
    const double omega = kTwoPi * static_cast<double>(k) / static_cast<double>(m);
    std::complex<double> psi = 0.0;
    for (int j = 0; j < tau; ++j) psi += factor.wold[j] * std::polar(1.0, -omega * j);
    const std::complex<double> h = std::exp(log_h[static_cast<std::size_t>(k)]);
    residual[k] = std::max(0.0, factor.innovation_variance * std::norm(psi) -
                                    2.0 * noise_variance * (psi / h).real() + noise_variance);
  }
  return one_sided(residual, rate_hz);
}

/// The analytic spectral models of a scenario's sources, or false if one of them has none.
bool analytic_models(const config::Scenario& s, int m, std::vector<AxisModel>& axes) {
  const auto& d = s.disturbance;
  if (d.varying_vibration || d.replay) return false;
  const double rate = s.loop.rate_hz;
  axes.assign(2, AxisModel{});
  for (auto& a : axes) {
    a.continuous = Eigen::VectorXd::Zero(m);
    a.noise_variance = s.sensor.noise_rms * s.sensor.noise_rms;
  }
  for (const auto& v : d.vibration) {
    if (v.axis < 0 || v.axis > 1) fail("bound: vibration axis {} is not x (0) or y (1)", v.axis);
    axes[static_cast<std::size_t>(v.axis)].lines.push_back(
        {kTwoPi * v.frequency_hz / rate, 0.5 * v.amplitude * v.amplitude});
  }
  if (d.power_law) {
    const auto& p = *d.power_law;
    Eigen::VectorXd shape = Eigen::VectorXd::Zero(m);
    for (Eigen::Index k = 1; k < m; ++k) {
      const double f = static_cast<double>(std::min<Eigen::Index>(k, m - k)) * rate / static_cast<double>(m);
      if (f >= p.f_min_hz) shape[k] = std::pow(f, p.index);
    }
    const double mean = shape.mean();
    if (!(mean > 0.0)) fail("bound: the power law has no power between f_min = {} Hz and Nyquist", p.f_min_hz);
    for (int axis : p.axes) {
      if (axis < 0 || axis > 1) fail("bound: power-law axis {} is not x (0) or y (1)", axis);
      axes[static_cast<std::size_t>(axis)].continuous += shape * (p.rms * p.rms / mean);
    }
  }
  return true;
}

/// Spectral models estimated from the Welch PSD of a long open-loop realization of the scenario's disturbance.
std::vector<AxisModel> estimated_models(const config::Scenario& s, const BoundOptions& options) {
  const double rate = s.loop.rate_hz;
  const Eigen::Index n = options.estimate_frames;
  if (n < 512) fail("bound: estimate_frames = {} must be at least 512", n);
  // collect: the summed disturbance of one long episode.
  disturbance::Sum sum = loop::make_disturbance(s.disturbance);
  sum.reset(RandomStreams(options.estimate_seed), static_cast<std::size_t>(n), rate);
  Eigen::MatrixXd series(n, 2);
  Eigen::VectorXd value(2);
  for (Eigen::Index k = 0; k < n; ++k) {
    sum.value(static_cast<std::size_t>(k), value);
    series.row(k) = value.transpose();
  }
  // estimate: Welch with segments of a power of two, at most 8192 and at least 8 per series.
  int length = 64;
  while (length * 2 <= std::min<Eigen::Index>(8192, n / 8)) length *= 2;
  const stats::Psd psd = stats::welch_psd(series, rate, length);
  std::vector<AxisModel> axes(2);
  for (Eigen::Index c = 0; c < 2; ++c) {
    AxisModel& a = axes[static_cast<std::size_t>(c)];
    a.noise_variance = s.sensor.noise_rms * s.sensor.noise_rms;
    a.continuous.resize(length);
    const Eigen::Index bins = length / 2 + 1;
    for (Eigen::Index j = 0; j < bins; ++j) {
      const bool edge = j == 0 || j == bins - 1;
      a.continuous[j] = psd.power(j, c) * rate * (edge ? 1.0 : 0.5);
      if (j > 0 && j < length - j) a.continuous[length - j] = a.continuous[j];
    }
    a.continuous[0] = a.continuous[1];  // Welch removes each segment's mean: the DC bin carries nothing.
  }
  return axes;
}

}  // namespace

SpectralFactor spectral_factor(const Eigen::Ref<const Eigen::VectorXd>& spectrum, int terms) {
  const Eigen::Index m = spectrum.size();
  if (m < 2) fail("spectral_factor: the spectrum needs at least 2 samples (got {})", m);
  if (terms < 1) fail("spectral_factor: terms = {} must be at least 1", terms);
  std::vector<std::complex<double>> log_s(static_cast<std::size_t>(m));
  for (Eigen::Index k = 0; k < m; ++k) {
    const double v = spectrum[k];
    if (!(v > 0.0) || !std::isfinite(v)) {
      fail("spectral_factor: S(omega_{}) = {} is not positive and finite (floor zero bands first)", k, v);
    }
    log_s[static_cast<std::size_t>(k)] = std::log(v);
  }
  // The cepstrum c_k = (1/M) sum_j log S_j e^{2 pi i j k / M}.
  Eigen::FFT<double> fft;
  std::vector<std::complex<double>> c;
  fft.inv(c, log_s);
  SpectralFactor f;
  f.variance = spectrum.mean();
  f.cepstrum.resize(m);
  for (Eigen::Index k = 0; k < m; ++k) f.cepstrum[k] = c[static_cast<std::size_t>(k)].real();
  f.innovation_variance = std::exp(f.cepstrum[0]);
  // The minimum-phase factor H(z) = exp(sum_{k>=1} c_k z^-k) = sum psi_n z^-n: n psi_n = sum_{k=1..n} k c_k psi_{n-k}.
  f.wold = Eigen::VectorXd::Zero(terms);
  f.wold[0] = 1.0;
  for (int n = 1; n < terms; ++n) {
    double sum = 0.0;
    for (int k = 1; k <= n && k < m / 2; ++k) sum += k * f.cepstrum[k] * f.wold[n - k];
    f.wold[n] = sum / n;
  }
  return f;
}

double prediction_error_variance(const SpectralFactor& factor, int horizon_frames) {
  if (horizon_frames < 1 || horizon_frames > factor.wold.size()) {
    fail("prediction_error_variance: horizon {} needs 1 .. {} Wold coefficients", horizon_frames, factor.wold.size());
  }
  return factor.innovation_variance * factor.wold.head(horizon_frames).squaredNorm();
}

Eigen::VectorXd autocovariance_from_spectrum(const Eigen::Ref<const Eigen::VectorXd>& spectrum, int lags) {
  const Eigen::Index m = spectrum.size();
  if (lags < 1 || lags > m) fail("autocovariance_from_spectrum: lags = {} must be in 1 .. {}", lags, m);
  std::vector<std::complex<double>> s(static_cast<std::size_t>(m));
  for (Eigen::Index k = 0; k < m; ++k) s[static_cast<std::size_t>(k)] = spectrum[k];
  Eigen::FFT<double> fft;
  std::vector<std::complex<double>> r;
  fft.inv(r, s);
  Eigen::VectorXd out(lags);
  for (int k = 0; k < lags; ++k) out[k] = r[static_cast<std::size_t>(k)].real();
  return out;
}

double finite_memory_prediction_error(const Eigen::Ref<const Eigen::VectorXd>& signal, double noise_variance,
                                      int horizon_frames, int memory_frames) {
  return finite_memory_mixture_error(signal, noise_variance, horizon_frames, {1.0}, memory_frames);
}

double mixture_prediction_error_variance(const SpectralFactor& factor, int lag_min_frames,
                                         const std::vector<double>& probabilities) {
  const auto lags = static_cast<Eigen::Index>(probabilities.size());
  const Eigen::Index terms = factor.wold.size();
  if (lag_min_frames < 1 || lags < 1 || terms <= lag_min_frames + lags) {
    fail("mixture_prediction_error_variance: lags {} .. {} need more than {} Wold coefficients (got {})",
         lag_min_frames, lag_min_frames + lags - 1, lag_min_frames + lags, terms);
  }
  const Eigen::Map<const Eigen::VectorXd> q(probabilities.data(), lags);
  const Eigen::VectorXd& psi = factor.wold;
  // The innovations still to come when the prediction is made, then the spread of the predictions across the lags.
  double error = 0.0;
  for (Eigen::Index i = 0; i < lags; ++i) error += q[i] * psi.head(lag_min_frames + i).squaredNorm();
  for (Eigen::Index k = 0; k + lag_min_frames + lags <= terms; ++k) {
    const Eigen::VectorXd row = psi.segment(lag_min_frames + k, lags);
    const double mean = q.dot(row);
    error += q.dot((row.array() - mean).square().matrix());
  }
  return factor.innovation_variance * error;
}

double finite_memory_mixture_error(const Eigen::Ref<const Eigen::VectorXd>& signal, double noise_variance,
                                   int lag_min_frames, const std::vector<double>& probabilities, int memory_frames) {
  const auto lags = static_cast<int>(probabilities.size());
  if (lag_min_frames < 1 || memory_frames < 1 || lags < 1) {
    fail("finite-memory prediction: horizon {} and memory {} must be at least 1, with at least one lag",
         lag_min_frames, memory_frames);
  }
  if (signal.size() < memory_frames + lag_min_frames + lags - 1) {
    fail("finite-memory prediction: needs {} autocovariance lags, got {}",
         memory_frames + lag_min_frames + lags - 1, signal.size());
  }
  const double r0 = signal[0];
  if (!(r0 > 0.0)) return 0.0;
  Eigen::MatrixXd toeplitz(memory_frames, memory_frames);
  for (int i = 0; i < memory_frames; ++i) {
    for (int j = 0; j < memory_frames; ++j) toeplitz(i, j) = signal[std::abs(i - j)];
  }
  toeplitz.diagonal().array() += noise_variance + 1e-12 * r0;
  Eigen::VectorXd r = Eigen::VectorXd::Zero(memory_frames);
  for (int i = 0; i < lags; ++i) {
    r += probabilities[static_cast<std::size_t>(i)] * signal.segment(lag_min_frames + i, memory_frames);
  }
  const Eigen::VectorXd w = toeplitz.ldlt().solve(r);
  return std::max(0.0, r0 - r.dot(w));
}

double ar1_prediction_error_variance(double phi, double innovation_variance, int horizon_frames) {
  if (!(std::abs(phi) < 1.0)) fail("ar1_prediction_error_variance: |phi| = {} must be below 1", std::abs(phi));
  return innovation_variance * (1.0 - std::pow(phi, 2 * horizon_frames)) / (1.0 - phi * phi);
}

ScenarioBound scenario_bound(const config::Scenario& scenario, const BoundOptions& options) {
  if (options.grid_points < 64) fail("bound: grid_points = {} must be at least 64", options.grid_points);
  if (!(options.psd_floor > 0.0 && options.psd_floor < 1.0)) {
    fail("bound: psd_floor = {} must be in (0, 1)", options.psd_floor);
  }
  ScenarioBound b;
  b.scenario = scenario.name;
  b.horizon_frames = scenario.loop.lag_frames;
  b.rate_hz = scenario.loop.rate_hz;
  b.noise_rms = scenario.sensor.noise_rms;
  b.psd_floor = options.psd_floor;
  const int tau = b.horizon_frames;
  const int jitter = scenario.loop.lag_jitter_frames;
  if (jitter > 0 && scenario.loop.lag_jitter_dwell_frames > 1.0) {
    fail("bound: loop.lag_jitter_dwell_frames = {} > 1 holds a lag over several commands, which a controller can "
         "learn from the past; the bound covers a lag drawn anew for every command (dwell 1) only",
         scenario.loop.lag_jitter_dwell_frames);
  }
  b.lag_jitter_frames = jitter;
  b.shown_lag_probabilities = loop::shown_lag_probabilities(tau, jitter);
  b.residual_psd_computed = jitter == 0;
  const std::vector<double>& lag_probabilities = b.shown_lag_probabilities;

  std::vector<AxisModel> models;
  b.method = analytic_models(scenario, options.grid_points, models) ? "model" : "estimated";
  if (b.method == "estimated") models = estimated_models(scenario, options);
  const Eigen::Index m = models[0].continuous.size();
  b.frequency_hz =
      Eigen::VectorXd::LinSpaced(m / 2 + 1, 0.0, b.rate_hz * static_cast<double>(m / 2) / static_cast<double>(m));
  // Finite memories must fit the autocovariance the grid resolves (an estimated spectrum has a short grid).
  for (int memory : options.memories_frames) {
    if (memory < 1) fail("bound: a memory of {} frames must be at least 1", memory);
    if (memory + tau + jitter <= m / 2) b.memories_frames.push_back(memory);
  }
  const int max_memory =
      b.memories_frames.empty() ? 0 : *std::max_element(b.memories_frames.begin(), b.memories_frames.end());

  std::vector<double> finite_total(b.memories_frames.size(), 0.0);
  double total = 0.0;
  for (std::size_t axis = 0; axis < models.size(); ++axis) {
    const AxisModel& model = models[axis];
    if (axis > 0 && same_model(model, models[0])) {  // e.g. the power law on both axes: the same bound, computed once
      total += b.axes[0].error_variance;
      for (std::size_t i = 0; i < finite_total.size(); ++i) {
        finite_total[i] += b.axes[0].finite_memory_error_variance[i];
      }
      b.axes.push_back(b.axes[0]);
      continue;
    }
    AxisBound a;
    for (const Line& line : model.lines) a.line_variance += line.variance;
    a.variance = model.continuous.mean() + a.line_variance;
    a.disturbance_psd = one_sided(model.continuous, b.rate_hz);

    // bound: the tau-step error of the observed signal (continuous part + white noise, zero bands floored), less the
    // noise; lines are perfectly predictable.
    Eigen::VectorXd observed = model.continuous.array() + model.noise_variance;
    const double peak = observed.maxCoeff();
    if (peak > 0.0) {
      const double floor = options.psd_floor * peak;
      for (Eigen::Index k = 0; k < m; ++k) {
        if (!(observed[k] > 0.0)) observed[k] = floor;
      }
      const SpectralFactor factor = spectral_factor(observed, jitter > 0 ? static_cast<int>(m / 2) : tau);
      a.innovation_variance = factor.innovation_variance;
      const double error = jitter > 0 ? mixture_prediction_error_variance(factor, tau, lag_probabilities)
                                      : prediction_error_variance(factor, tau);
      a.error_variance = std::max(0.0, error - model.noise_variance);
      if (jitter == 0) a.residual_psd = optimal_residual_psd(factor, model.noise_variance, tau, b.rate_hz);
    } else if (jitter == 0) {
      a.residual_psd = Eigen::VectorXd::Zero(m / 2 + 1);
    }
    // A line is known exactly from the infinite past, but under a jittering lag its values at the lags still differ:
    // the best position, their q-average, leaves sum_j q_j R(0) - sum_{j,m} q_j q_m R(j - m), R(h) = v cos(omega h)
    // (exactly zero at a fixed lag, q = {1}).
    for (const Line& line : model.lines) {
      double kept = 0.0;
      for (int j = 0; j <= jitter; ++j) {
        for (int i = 0; i <= jitter; ++i) {
          kept += lag_probabilities[static_cast<std::size_t>(j)] * lag_probabilities[static_cast<std::size_t>(i)] *
                  std::cos(line.omega * (j - i));
        }
      }
      a.error_variance += line.variance * (1.0 - kept);
    }

    // finite memory: exact, from the unfloored autocovariance with the lines added.
    if (max_memory > 0) {
      Eigen::VectorXd r = autocovariance_from_spectrum(model.continuous, max_memory + tau + jitter);
      for (const Line& line : model.lines) {
        for (Eigen::Index k = 0; k < r.size(); ++k) {
          r[k] += line.variance * std::cos(line.omega * static_cast<double>(k));
        }
      }
      for (std::size_t i = 0; i < b.memories_frames.size(); ++i) {
        const double e =
            finite_memory_mixture_error(r, model.noise_variance, tau, lag_probabilities, b.memories_frames[i]);
        a.finite_memory_error_variance.push_back(e);
        finite_total[i] += e;
      }
    }
    total += a.error_variance;
    b.axes.push_back(std::move(a));
  }
  b.bound_rms = std::sqrt(total);
  for (double e : finite_total) b.finite_memory_rms.push_back(std::sqrt(e));

  // The optimal integrator: with a jittering lag by simulation (no longer time-invariant), else on the same model.
  if (jitter > 0) {
    b.integrator_method = "simulated";
    b.integrator_seconds = options.estimate_frames / b.rate_hz;
    const control::GainSearch search =
        control::tune_integrator(scenario, b.integrator_seconds, options.estimate_seed);
    b.integrator_gain = search.gain;
    b.integrator_rms = search.rms;
    return b;
  }
  b.integrator_method = "model";
  std::vector<IntegratorError> errors;
  for (const AxisModel& model : models) errors.emplace_back(model, tau);
  const auto [gain, error] = minimise_gain(
      [&](double g) {
        double e = 0.0;
        for (const IntegratorError& axis_error : errors) e += axis_error(g);
        return e;
      },
      stats::integrator_gain_limit(tau));
  b.integrator_gain = gain;
  b.integrator_rms = std::sqrt(error);
  return b;
}

Eigen::MatrixXd resample_psd(const ScenarioBound& bound, std::size_t axis,
                             const Eigen::Ref<const Eigen::VectorXd>& frequency_hz) {
  if (axis >= bound.axes.size()) fail("resample_psd: axis {} of {}", axis, bound.axes.size());
  const AxisBound& a = bound.axes[axis];
  const Eigen::Index bins = bound.frequency_hz.size();
  const double df = bins > 1 ? bound.frequency_hz[1] - bound.frequency_hz[0] : 1.0;
  Eigen::MatrixXd out(frequency_hz.size(), 2);
  for (Eigen::Index i = 0; i < frequency_hz.size(); ++i) {
    const double x = std::clamp(frequency_hz[i] / df, 0.0, static_cast<double>(bins - 1));
    const auto j = std::min<Eigen::Index>(static_cast<Eigen::Index>(x), bins - 2);
    const double t = x - static_cast<double>(j);
    out(i, 0) = bound.residual_psd_computed ? (1.0 - t) * a.residual_psd[j] + t * a.residual_psd[j + 1]
                                            : std::numeric_limits<double>::quiet_NaN();
    out(i, 1) = (1.0 - t) * a.disturbance_psd[j] + t * a.disturbance_psd[j + 1];
  }
  return out;
}

nlohmann::json to_json(const ScenarioBound& b) {
  nlohmann::json finite = nlohmann::json::array();
  for (std::size_t i = 0; i < b.memories_frames.size() && i < b.finite_memory_rms.size(); ++i) {
    finite.push_back({{"memory_frames", b.memories_frames[i]}, {"rms", b.finite_memory_rms[i]}});
  }
  nlohmann::json axes = nlohmann::json::array();
  for (const AxisBound& a : b.axes) {
    axes.push_back({{"variance", a.variance},
                    {"line_variance", a.line_variance},
                    {"innovation_variance", a.innovation_variance},
                    {"error_variance", a.error_variance}});
  }
  const double reduction = b.integrator_rms > 0.0 ? 100.0 * (1.0 - b.bound_rms / b.integrator_rms) : 0.0;
  nlohmann::json j{{"bound_rms", b.bound_rms},
                   {"integrator_rms", b.integrator_rms},
                   {"integrator_gain", b.integrator_gain},
                   {"reduction_percent", reduction},
                   {"horizon_frames", b.horizon_frames},
                   {"lag_jitter_frames", b.lag_jitter_frames},
                   {"shown_lag_probabilities", b.shown_lag_probabilities},
                   {"integrator_method", b.integrator_method},
                   {"method", b.method},
                   {"psd_floor", b.psd_floor},
                   {"noise_rms", b.noise_rms},
                   {"finite_memory", finite},
                   {"axes", axes}};
  if (b.integrator_method == "simulated") j["integrator_seconds"] = b.integrator_seconds;
  if (b.axes.size() >= 2) {
    j["bound_rms_x"] = std::sqrt(b.axes[0].error_variance);
    j["bound_rms_y"] = std::sqrt(b.axes[1].error_variance);
  }
  return j;
}

}  // namespace aorl::analysis
