#include "aorl/disturbance/sources.hpp"

#include <cmath>
#include <complex>
#include <numbers>

#include <fmt/format.h>
#include <unsupported/Eigen/FFT>

#include "aorl/core/error.hpp"

namespace aorl::disturbance {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

const char* axis_name(int axis) { return axis == 0 ? "x" : axis == 1 ? "y" : "?"; }

void check_axis(int axis, const char* source) {
  if (axis != 0 && axis != 1) fail("{}: the axis must be 0 (x) or 1 (y), got {}", source, axis);
}

void check_rate(double rate_hz, const char* source) {
  if (!(rate_hz > 0.0) || !std::isfinite(rate_hz)) {
    fail("{}: the loop rate must be positive, got {} Hz", source, rate_hz);
  }
}

}  // namespace

// ---- Vibration ----

Vibration::Vibration(const VibrationParams& params) : params_(params) {
  check_axis(params.axis, "vibration");
  if (!std::isfinite(params.frequency_hz) || params.frequency_hz < 0.0) {
    fail("vibration: the frequency must be finite and non-negative, got {} Hz", params.frequency_hz);
  }
  if (!std::isfinite(params.amplitude)) fail("vibration: the amplitude must be finite, got {}", params.amplitude);
  if (params.phase_rad && !std::isfinite(*params.phase_rad)) {
    fail("vibration: the phase must be finite, got {} rad", *params.phase_rad);
  }
  if (params.phase_rad) phase_rad_ = *params.phase_rad;
}

void Vibration::reset(Rng& rng, std::size_t /*n_frames*/, double rate_hz) {
  check_rate(rate_hz, "vibration");
  rate_hz_ = rate_hz;
  phase_rad_ = params_.phase_rad ? *params_.phase_rad : uniform(rng, 0.0, kTwoPi);
}

void Vibration::add_to(std::size_t k, Eigen::Ref<Eigen::VectorXd> out) {
  out(params_.axis) +=
      params_.amplitude * std::sin(kTwoPi * params_.frequency_hz * static_cast<double>(k) / rate_hz_ + phase_rad_);
}

std::string Vibration::describe() const {
  return fmt::format("vibration {} {:g} Hz {:g} lambda/D", axis_name(params_.axis), params_.frequency_hz,
                     params_.amplitude);
}

// ---- PowerLaw ----

PowerLaw::PowerLaw(const PowerLawParams& params) : params_(params) {
  if (!std::isfinite(params.index)) fail("power law: the index must be finite, got {}", params.index);
  if (!std::isfinite(params.f_min_hz) || params.f_min_hz < 0.0) {
    fail("power law: f_min must be finite and non-negative, got {} Hz", params.f_min_hz);
  }
  if (!std::isfinite(params.rms) || params.rms < 0.0) {
    fail("power law: the RMS must be finite and non-negative, got {}", params.rms);
  }
  if (params.axes.empty()) fail("power law: no axes");
  for (int axis : params.axes) check_axis(axis, "power law");
}

void PowerLaw::reset(Rng& rng, std::size_t n_frames, double rate_hz) {
  check_rate(rate_hz, "power law");
  if (n_frames < 2) fail("power law: an episode needs at least 2 frames, got {}", n_frames);
  const auto n = static_cast<Eigen::Index>(n_frames);
  const Eigen::Index n_bins = n / 2 + 1;
  const bool even = n % 2 == 0;

  // Square root of the PSD shape per bin: zero at DC and below f_min.
  std::vector<double> shape(static_cast<std::size_t>(n_bins), 0.0);
  bool any = false;
  for (Eigen::Index j = 1; j < n_bins; ++j) {
    const double f = static_cast<double>(j) * rate_hz / static_cast<double>(n);
    if (f >= params_.f_min_hz) {
      shape[static_cast<std::size_t>(j)] = std::pow(f, 0.5 * params_.index);
      any = true;
    }
  }
  if (!any) {
    fail("power law: no frequency between f_min = {} Hz and Nyquist {} Hz for {} frames at {} Hz", params_.f_min_hz,
         rate_hz / 2.0, n_frames, rate_hz);
  }

  Eigen::FFT<double> fft;
  fft.SetFlag(Eigen::FFT<double>::HalfSpectrum);
  std::vector<std::complex<double>> spectrum(static_cast<std::size_t>(n_bins));
  std::vector<double> realization;
  series_.resize(n, static_cast<Eigen::Index>(params_.axes.size()));
  for (Eigen::Index c = 0; c < series_.cols(); ++c) {
    // Complex Gaussian amplitudes with E|X_j|^2 = shape_j^2; a real Nyquist bin of the same mean power. Two draws per
    // bin always, so that the stream position does not depend on f_min.
    spectrum[0] = 0.0;
    for (Eigen::Index j = 1; j < n_bins; ++j) {
      const double re = standard_normal(rng);
      const double im = standard_normal(rng);
      const double a = shape[static_cast<std::size_t>(j)];
      spectrum[static_cast<std::size_t>(j)] = (even && j == n_bins - 1)
                                                  ? std::complex<double>(a * re, 0.0)
                                                  : std::complex<double>(a * re, a * im) * std::numbers::sqrt2 * 0.5;
    }
    fft.inv(realization, spectrum, n);
    auto column = series_.col(c);
    column = Eigen::Map<const Eigen::VectorXd>(realization.data(), n);
    const double current = std::sqrt(column.squaredNorm() / static_cast<double>(n));
    column *= current > 0.0 ? params_.rms / current : 0.0;
  }
}

void PowerLaw::add_to(std::size_t k, Eigen::Ref<Eigen::VectorXd> out) {
  if (series_.rows() == 0) return;
  const auto row = static_cast<Eigen::Index>(k % static_cast<std::size_t>(series_.rows()));
  for (std::size_t c = 0; c < params_.axes.size(); ++c) {
    out(params_.axes[c]) += series_(row, static_cast<Eigen::Index>(c));
  }
}

std::string PowerLaw::describe() const {
  std::string axes;
  for (int axis : params_.axes) axes += axes.empty() ? axis_name(axis) : fmt::format(",{}", axis_name(axis));
  return fmt::format("power law f^{:.4g} above {:g} Hz {:g} lambda/D RMS on {}", params_.index, params_.f_min_hz,
                     params_.rms, axes);
}

// ---- VaryingVibration ----

VaryingVibration::VaryingVibration(const VaryingVibrationParams& params) : params_(params) {
  check_axis(params.axis, "varying vibration");
  if (!std::isfinite(params.amplitude_min) || !std::isfinite(params.amplitude_max) ||
      params.amplitude_min > params.amplitude_max) {
    fail("varying vibration: the amplitude range [{}, {}] is not a finite interval", params.amplitude_min,
         params.amplitude_max);
  }
  if (!std::isfinite(params.frequency_min_hz) || !std::isfinite(params.frequency_max_hz) ||
      params.frequency_min_hz < 0.0 || params.frequency_min_hz > params.frequency_max_hz) {
    fail("varying vibration: the frequency range [{}, {}] Hz is not a finite non-negative interval",
         params.frequency_min_hz, params.frequency_max_hz);
  }
  if (params.redraw_every < 1) {
    fail("varying vibration: redraw_every must be at least 1 frame, got {}", params.redraw_every);
  }
}

void VaryingVibration::reset(Rng& rng, std::size_t /*n_frames*/, double rate_hz) {
  check_rate(rate_hz, "varying vibration");
  rate_hz_ = rate_hz;
  base_seed_ = rng();
  enter_segment(0);
}

void VaryingVibration::enter_segment(std::size_t segment) {
  segment_ = segment;
  segment_start_ = segment * static_cast<std::size_t>(params_.redraw_every);
  rng_.seed(mix_seed(base_seed_ + segment));
  redraw();
}

void VaryingVibration::redraw() {
  amplitude_ = uniform(rng_, params_.amplitude_min, params_.amplitude_max);
  frequency_hz_ = uniform(rng_, params_.frequency_min_hz, params_.frequency_max_hz);
  phase_rad_ = uniform(rng_, 0.0, kTwoPi);
}

void VaryingVibration::add_to(std::size_t k, Eigen::Ref<Eigen::VectorXd> out) {
  const std::size_t segment = k / static_cast<std::size_t>(params_.redraw_every);
  if (segment != segment_) enter_segment(segment);
  const double t = static_cast<double>(k - segment_start_) / rate_hz_;
  out(params_.axis) += amplitude_ * std::sin(kTwoPi * frequency_hz_ * t + phase_rad_);
}

std::string VaryingVibration::describe() const {
  return fmt::format("varying vibration {} {:g}-{:g} Hz {:g}-{:g} lambda/D redrawn every {} frames",
                     axis_name(params_.axis), params_.frequency_min_hz, params_.frequency_max_hz,
                     params_.amplitude_min, params_.amplitude_max, params_.redraw_every);
}

}  // namespace aorl::disturbance
