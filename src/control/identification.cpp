#include "aorl/control/identification.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>

#include <Eigen/Cholesky>
#include <unsupported/Eigen/FFT>

#include "aorl/control/integrator.hpp"
#include "aorl/core/error.hpp"
#include "aorl/core/statistics.hpp"
#include "aorl/core/units.hpp"
#include "aorl/loop/tiptilt_env.hpp"

namespace aorl::control {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr int kPeakHalfWidth = 6;  // bins either side of a peak used to fit it, and removed from the background

/// Median of p[lo .. hi] (clipped to the array), or -1 if that is empty.
double median(const Eigen::VectorXd& p, Eigen::Index lo, Eigen::Index hi) {
  std::vector<double> values;
  for (Eigen::Index i = std::max<Eigen::Index>(lo, 0); i <= std::min<Eigen::Index>(hi, p.size() - 1); ++i) {
    values.push_back(p[i]);
  }
  if (values.empty()) return -1.0;
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

/// The local background of a PSD at bin j: the larger of the medians of the 16 bins on each side, beyond a gap of 3
/// bins. A vibration stands above both sides; a steep edge of a continuous spectrum (the power law's cut) does not.
double local_background(const Eigen::VectorXd& p, Eigen::Index j) {
  constexpr Eigen::Index kGap = 3, kWidth = 16;
  const double left = median(p, j - kGap - kWidth, j - kGap - 1);
  const double right = median(p, j + kGap + 1, j + kGap + kWidth);
  const double b = std::max(left, right);
  return b >= 0.0 ? b : p[j];
}

/// The periodogram |sum_t w_t x_t e^{-i omega t}|^2 of the whole series with a Hann window, at omega (rad/frame).
double periodogram(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::VectorXd& window, double omega) {
  std::complex<double> sum = 0.0;
  std::complex<double> phasor = 1.0;
  const std::complex<double> step = std::polar(1.0, -omega);
  for (Eigen::Index t = 0; t < x.size(); ++t) {
    sum += window[t] * x[t] * phasor;
    phasor *= step;
    if ((t & 1023) == 1023) phasor /= std::abs(phasor);  // keep the recursion on the unit circle
  }
  return std::norm(sum);
}

/// The frequency (Hz) that maximises the whole-series periodogram within +-half_width_hz of centre_hz.
double refine_frequency(const Eigen::Ref<const Eigen::VectorXd>& x, double rate_hz, double centre_hz,
                        double half_width_hz) {
  const Eigen::Index n = x.size();
  Eigen::VectorXd window(n);
  for (Eigen::Index t = 0; t < n; ++t)
    window[t] = 0.5 - 0.5 * std::cos(kTwoPi * static_cast<double>(t) / static_cast<double>(n));
  const Eigen::VectorXd centred = x.array() - x.mean();
  auto power = [&](double f) { return periodogram(centred, window, kTwoPi * f / rate_hz); };
  // coarse: 41 points over the interval; fine: golden section around the best.
  const int coarse = 41;
  double best_f = centre_hz, best = -1.0;
  const double step = 2.0 * half_width_hz / (coarse - 1);
  for (int i = 0; i < coarse; ++i) {
    const double f = centre_hz - half_width_hz + step * i;
    if (f <= 0.0) continue;
    const double p = power(f);
    if (p > best) {
      best = p;
      best_f = f;
    }
  }
  double a = std::max(best_f - step, 1e-9), b = best_f + step;
  const double golden = 0.5 * (std::sqrt(5.0) - 1.0);
  double c = b - golden * (b - a), d = a + golden * (b - a);
  double pc = power(c), pd = power(d);
  for (int it = 0; it < 30; ++it) {
    if (pc > pd) {
      b = d;
      d = c;
      pd = pc;
      c = b - golden * (b - a);
      pc = power(c);
    } else {
      a = c;
      c = d;
      pc = pd;
      d = a + golden * (b - a);
      pd = power(d);
    }
  }
  return 0.5 * (a + b);
}

/// The autocorrelation rho(m), m = 0 .. count-1, of the AR(2) resonance with poles r e^{+-i theta}.
void resonance_autocorrelation(double r, double theta, Eigen::VectorXd& rho) {
  const double k = (1.0 - r * r) / (1.0 + r * r) / std::tan(theta);
  double rm = 1.0;
  for (Eigen::Index m = 0; m < rho.size(); ++m) {
    rho[m] = rm * (std::cos(theta * m) + k * std::sin(theta * m));
    rm *= r;
  }
}

/// Fits the damping and variance of a resonance at frequency f to the excess PSD around a peak.
struct PeakFit {
  double damping = 0.0;
  double variance = 0.0;
};
/// The Welch estimator's response: the autocorrelation rho_w(m) of the periodic Hann window of `length` frames and the
/// one-sided density scaling 2 / (rate sum w^2), so that E[P(omega_j)] = scale sum_m R(m) rho_w(m) cos(omega_j m).
struct WelchKernel {
  Eigen::VectorXd window_corr;
  double scale = 0.0;
  WelchKernel(int length, double rate_hz) : window_corr(length) {
    Eigen::VectorXd window(length);
    for (int i = 0; i < length; ++i) window[i] = 0.5 - 0.5 * std::cos(kTwoPi * i / length);
    for (int m = 0; m < length; ++m) window_corr[m] = window.head(length - m).dot(window.tail(length - m));
    scale = 2.0 / (rate_hz * window.squaredNorm());
  }
};

PeakFit fit_peak(const Eigen::VectorXd& excess, Eigen::Index first_bin, const WelchKernel& kernel, double rate_hz,
                 double frequency_hz, const IdentificationOptions& options) {
  const auto length = static_cast<int>(kernel.window_corr.size());
  const Eigen::VectorXd& window_corr = kernel.window_corr;
  const double scale = kernel.scale;
  // cos(omega_j m) for the fitted bins.
  const Eigen::Index bins = excess.size();
  Eigen::MatrixXd cosines(bins, length);
  for (Eigen::Index j = 0; j < bins; ++j) {
    const double omega = kTwoPi * static_cast<double>(first_bin + j) / length;
    for (int m = 0; m < length; ++m) cosines(j, m) = (m == 0 ? 1.0 : 2.0) * std::cos(omega * m);
  }
  Eigen::VectorXd rho(length);
  auto shape = [&](double zeta) {
    // The expected Welch PSD of a unit-variance resonance: scale sum_m rho(m) rho_w(m) cos(omega_j m).
    const double wn = kTwoPi * frequency_hz / rate_hz;
    resonance_autocorrelation(std::exp(-zeta * wn), wn * std::sqrt(1.0 - zeta * zeta), rho);
    return Eigen::VectorXd(scale * (cosines * rho.cwiseProduct(window_corr)));
  };
  auto cost = [&](double zeta, double* variance) {
    const Eigen::VectorXd m = shape(zeta);
    const double s = std::max(0.0, excess.dot(m) / m.squaredNorm());
    if (variance) *variance = s;
    return (excess - s * m).squaredNorm();
  };
  // coarse log grid, then golden section on log zeta around the best.
  const int grid = 40;
  const double lo = std::log(options.min_damping), hi = std::log(options.max_damping);
  double best_z = lo, best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < grid; ++i) {
    const double z = lo + (hi - lo) * i / (grid - 1);
    const double c = cost(std::exp(z), nullptr);
    if (c < best) {
      best = c;
      best_z = z;
    }
  }
  const double step = (hi - lo) / (grid - 1);
  double a = std::max(lo, best_z - step), b = std::min(hi, best_z + step);
  const double golden = 0.5 * (std::sqrt(5.0) - 1.0);
  double c = b - golden * (b - a), d = a + golden * (b - a);
  double fc = cost(std::exp(c), nullptr), fd = cost(std::exp(d), nullptr);
  for (int it = 0; it < 25; ++it) {
    if (fc < fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - golden * (b - a);
      fc = cost(std::exp(c), nullptr);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + golden * (b - a);
      fd = cost(std::exp(d), nullptr);
    }
  }
  PeakFit fit;
  double z = 0.5 * (a + b);
  if (cost(std::exp(z), nullptr) > best) z = best_z;
  fit.damping = std::exp(z);
  cost(fit.damping, &fit.variance);
  return fit;
}

/// Whether the AR(1) or AR(2) recursion with these coefficients is stationary (poles strictly inside the unit circle).
bool stationary(const Eigen::VectorXd& a) {
  constexpr double kMargin = 1e-9;
  if (!a.allFinite()) return false;
  if (a.size() == 1) return std::abs(a[0]) < 1.0 - kMargin;
  return std::abs(a[1]) < 1.0 - kMargin && a[0] + a[1] < 1.0 - kMargin && a[1] - a[0] < 1.0 - kMargin;
}

}  // namespace

Eigen::MatrixXd pseudo_open_loop(const control::Telemetry& telemetry) {
  return telemetry.observation + telemetry.correction / units::kRadPerLambdaD;
}

control::Telemetry identification_run(const config::Scenario& scenario, double seconds, std::uint64_t seed, double gain) {
  const double limit = stats::integrator_gain_limit(scenario.loop.lag_frames);
  if (!(gain > 0.0 && gain < limit))
    fail("identification run: gain {} is not in (0, {}) (stability limit)", gain, limit);
  if (!(seconds > 0.0)) fail("identification run: {} s must be positive", seconds);
  config::Scenario s = scenario;
  const auto frames = static_cast<std::size_t>(std::max<long long>(1, std::llround(seconds * s.loop.rate_hz)));
  s.loop.episode_length = static_cast<int>(frames);
  loop::TipTiltEnvironment env(s);
  Integrator integrator(gain, 0.0, env.action_size());
  return control::run_closed_loop(env, integrator, seed, frames);
}

double default_identification_gain(int lag_frames) { return 0.5 * stats::integrator_gain_limit(lag_frames); }

Eigen::Vector2d Resonance::ar_coefficients(double rate_hz) const {
  const double wn = kTwoPi * frequency_hz / rate_hz;
  const double r = std::exp(-damping * wn);
  const double theta = wn * std::sqrt(1.0 - damping * damping);
  return {2.0 * r * std::cos(theta), -r * r};
}

double Resonance::innovation_variance(double rate_hz) const {
  const Eigen::Vector2d a = ar_coefficients(rate_hz);
  // var(x) = var(e) (1 - a2) / ((1 + a2) ((1 - a2)^2 - a1^2)).
  return variance * (1.0 + a[1]) * ((1.0 - a[1]) * (1.0 - a[1]) - a[0] * a[0]) / (1.0 - a[1]);
}

ArModel yule_walker(const Eigen::Ref<const Eigen::VectorXd>& autocovariance, int order) {
  if (order < 1 || autocovariance.size() < order + 1) {
    fail("yule_walker: order {} needs {} autocovariance lags, got {}", order, order + 1, autocovariance.size());
  }
  Eigen::MatrixXd toeplitz(order, order);
  for (int i = 0; i < order; ++i) {
    for (int j = 0; j < order; ++j) toeplitz(i, j) = autocovariance[std::abs(i - j)];
  }
  ArModel m;
  m.coefficients = toeplitz.ldlt().solve(autocovariance.segment(1, order));
  m.innovation_variance = std::max(0.0, autocovariance[0] - m.coefficients.dot(autocovariance.segment(1, order)));
  return m;
}

DisturbanceModel identify_disturbance(const Eigen::Ref<const Eigen::MatrixXd>& pol, double rate_hz,
                                      const IdentificationOptions& options) {
  const Eigen::Index n = pol.rows();
  if (n < 256) fail("identification: the series has {} frames, at least 256 are needed", n);
  if (options.turbulence_order < 1 || options.turbulence_order > 2) {
    fail("identification: turbulence_order = {} must be 1 or 2", options.turbulence_order);
  }
  if (!(options.min_damping > 0.0 && options.min_damping < options.max_damping && options.max_damping < 1.0)) {
    fail("identification: damping range [{}, {}] must satisfy 0 < min < max < 1", options.min_damping,
         options.max_damping);
  }
  int length = 64;
  while (length * 2 <= std::min<Eigen::Index>(options.segment_length, n / 4)) length *= 2;
  const stats::Psd psd = stats::welch_psd(pol, rate_hz, length);
  const Eigen::Index bins = length / 2 + 1;
  const double df = rate_hz / length;
  const WelchKernel kernel(length, rate_hz);

  DisturbanceModel model;
  model.rate_hz = rate_hz;
  for (Eigen::Index c = 0; c < pol.cols(); ++c) {
    AxisDisturbanceModel axis;
    const Eigen::VectorXd p = psd.power.col(c);
    const double variance = (pol.col(c).array() - pol.col(c).mean()).square().mean();

    // peaks: local maxima far above the local background on both sides.
    Eigen::VectorXd background(bins);
    for (Eigen::Index j = 0; j < bins; ++j) background[j] = local_background(p, j);
    std::vector<Eigen::Index> candidates;
    const auto first = std::max<Eigen::Index>(3, static_cast<Eigen::Index>(std::ceil(options.min_peak_hz / df)));
    for (Eigen::Index j = first; j + 2 < bins; ++j) {
      const bool local_max = p[j] >= p[j - 1] && p[j] >= p[j + 1] && p[j] >= p[j - 2] && p[j] >= p[j + 2];
      if (local_max && p[j] > options.peak_threshold * background[j]) candidates.push_back(j);
    }
    std::sort(candidates.begin(), candidates.end(),
              [&](Eigen::Index a, Eigen::Index b) { return p[a] - background[a] > p[b] - background[b]; });
    std::vector<Eigen::Index> peaks;
    for (Eigen::Index j : candidates) {
      if (static_cast<int>(peaks.size()) >= options.max_vibrations) break;
      const bool near =
          std::any_of(peaks.begin(), peaks.end(), [&](Eigen::Index k) { return std::abs(k - j) <= kPeakHalfWidth; });
      if (!near) peaks.push_back(j);
    }

    // vibrations: frequency on the whole series, damping and variance on the Welch peak.
    Eigen::VectorXd smooth = p;  // the PSD with the peaks replaced by the background
    for (Eigen::Index j : peaks) {
      Resonance r;
      r.frequency_hz = refine_frequency(pol.col(c), rate_hz, static_cast<double>(j) * df, df);
      const Eigen::Index lo = std::max<Eigen::Index>(1, j - kPeakHalfWidth);
      const Eigen::Index hi = std::min<Eigen::Index>(bins - 1, j + kPeakHalfWidth);
      const Eigen::VectorXd excess = (p.segment(lo, hi - lo + 1) - background.segment(lo, hi - lo + 1)).cwiseMax(0.0);
      const PeakFit fit = fit_peak(excess, lo, kernel, rate_hz, r.frequency_hz, options);
      r.damping = fit.damping;
      r.variance = fit.variance;
      if (r.variance > 0.0) axis.vibrations.push_back(r);
      smooth.segment(lo, hi - lo + 1) = background.segment(lo, hi - lo + 1);
    }

    // noise: the floor of the top 5% of frequencies (one-sided density N0 -> variance N0 rate / 2).
    const Eigen::Index top = std::max<Eigen::Index>(1, bins / 20);
    Eigen::VectorXd tail = smooth.tail(top);
    std::nth_element(tail.data(), tail.data() + top / 2, tail.data() + top);
    axis.noise_variance = std::max(tail[top / 2] * rate_hz / 2.0, options.noise_floor * variance);

    // background: Yule-Walker on the autocovariance of the peak-free PSD, less the noise.
    std::vector<std::complex<double>> two_sided(static_cast<std::size_t>(length));
    for (Eigen::Index j = 0; j < bins; ++j) {
      const bool edge = j == 0 || j == bins - 1;
      const double s = smooth[j] * rate_hz * (edge ? 1.0 : 0.5);
      two_sided[static_cast<std::size_t>(j)] = s;
      if (j > 0 && j < length - j) two_sided[static_cast<std::size_t>(length - j)] = s;
    }
    Eigen::FFT<double> fft;
    std::vector<std::complex<double>> r;
    fft.inv(r, two_sided);
    Eigen::VectorXd acov(options.turbulence_order + 1);
    for (int k = 0; k <= options.turbulence_order; ++k) acov[k] = r[static_cast<std::size_t>(k)].real();
    const double total = acov[0];
    acov[0] = std::max(total - axis.noise_variance, 1e-3 * total);
    axis.turbulence = yule_walker(acov, options.turbulence_order);
    if (!stationary(axis.turbulence.coefficients)) {  // the noise took too much: fit the background as it is
      acov[0] = total;
      axis.turbulence = yule_walker(acov, options.turbulence_order);
    }
    if (!stationary(axis.turbulence.coefficients) || !(total > 1e-9 * variance)) {
      // no background worth modelling (e.g. pure vibrations): white, at the level that is left.
      axis.turbulence.coefficients.setZero();
      axis.turbulence.innovation_variance = std::max(0.0, total - axis.noise_variance);
    }
    model.axes.push_back(std::move(axis));
  }
  return model;
}

nlohmann::json DisturbanceModel::to_json() const {
  nlohmann::json j;
  j["rate_hz"] = rate_hz;
  j["units"] = {{"frequency_hz", "Hz"}, {"damping", "ratio"}, {"variance", "(lambda/D)^2"}};
  for (const AxisDisturbanceModel& a : axes) {
    nlohmann::json axis;
    axis["vibrations"] = nlohmann::json::array();
    for (const Resonance& r : a.vibrations) {
      axis["vibrations"].push_back({{"frequency_hz", r.frequency_hz},
                                    {"damping", r.damping},
                                    {"variance", r.variance},
                                    {"amplitude", std::sqrt(2.0 * r.variance)}});
    }
    axis["turbulence"] = {
        {"ar_coefficients", std::vector<double>(a.turbulence.coefficients.data(),
                                                a.turbulence.coefficients.data() + a.turbulence.coefficients.size())},
        {"innovation_variance", a.turbulence.innovation_variance}};
    axis["noise_variance"] = a.noise_variance;
    j["axes"].push_back(axis);
  }
  return j;
}

}  // namespace aorl::control
