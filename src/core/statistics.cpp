#include "aorl/core/statistics.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <unsupported/Eigen/FFT>

#include "aorl/core/error.hpp"

namespace aorl::stats {

Rms rms(const Eigen::Ref<const Eigen::MatrixXd>& series) {
  if (series.rows() == 0) fail("rms: the series has no frames");
  const double n = static_cast<double>(series.rows());
  Rms result;
  result.per_axis = (series.colwise().squaredNorm() / n).cwiseSqrt().transpose();
  result.total = std::sqrt(series.squaredNorm() / n);
  return result;
}

Psd welch_psd(const Eigen::Ref<const Eigen::MatrixXd>& series, double rate_hz, int segment_length) {
  const Eigen::Index n = series.rows();
  if (!(rate_hz > 0.0)) fail("welch_psd: the sample rate must be positive (got {} Hz)", rate_hz);
  if (segment_length < 0) fail("welch_psd: the segment length must be positive (got {})", segment_length);
  const Eigen::Index length = segment_length > 0 ? segment_length : std::min<Eigen::Index>(n, 1024);
  if (length < 2) fail("welch_psd: a segment needs at least 2 samples (series of {} frames)", n);
  if (n < length) fail("welch_psd: the series ({} frames) is shorter than the segment ({} frames)", n, length);

  // Periodic Hann window (scipy.signal.get_window("hann", L), the default of scipy.signal.welch).
  std::vector<double> window(static_cast<std::size_t>(length));
  for (Eigen::Index i = 0; i < length; ++i) {
    window[static_cast<std::size_t>(i)] =
        0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * static_cast<double>(i) / static_cast<double>(length));
  }
  double window_power = 0.0;
  for (double w : window) window_power += w * w;

  const Eigen::Index step = length - length / 2;
  const Eigen::Index n_segments = (n - length) / step + 1;
  const Eigen::Index n_bins = length / 2 + 1;

  Psd psd;
  psd.frequency_hz.resize(n_bins);
  for (Eigen::Index j = 0; j < n_bins; ++j) {
    psd.frequency_hz(j) = static_cast<double>(j) * rate_hz / static_cast<double>(length);
  }
  psd.power.setZero(n_bins, series.cols());

  Eigen::FFT<double> fft;
  fft.SetFlag(Eigen::FFT<double>::HalfSpectrum);
  std::vector<double> segment(static_cast<std::size_t>(length));
  std::vector<std::complex<double>> spectrum;
  for (Eigen::Index c = 0; c < series.cols(); ++c) {
    for (Eigen::Index s = 0; s < n_segments; ++s) {
      const auto block = series.col(c).segment(s * step, length);
      const double mean = block.mean();
      for (Eigen::Index i = 0; i < length; ++i) {
        segment[static_cast<std::size_t>(i)] = (block(i) - mean) * window[static_cast<std::size_t>(i)];
      }
      fft.fwd(spectrum, segment);
      for (Eigen::Index j = 0; j < n_bins; ++j) psd.power(j, c) += std::norm(spectrum[static_cast<std::size_t>(j)]);
    }
  }

  // Density scaling, averaged over segments; one-sided: every bin but DC (and Nyquist for even lengths) doubled.
  psd.power /= rate_hz * window_power * static_cast<double>(n_segments);
  const Eigen::Index last_doubled = (length % 2 == 0) ? n_bins - 2 : n_bins - 1;
  if (last_doubled >= 1) psd.power.middleRows(1, last_doubled) *= 2.0;
  return psd;
}

std::complex<double> integrator_rejection(double frequency_hz, double gain, int lag_frames, double rate_hz) {
  const double omega = 2.0 * std::numbers::pi * frequency_hz / rate_hz;
  const std::complex<double> one_minus = 1.0 - std::polar(1.0, -omega);
  return one_minus / (one_minus + gain * std::polar(1.0, -omega * lag_frames));
}

double integrator_gain_limit(int lag_frames) {
  if (lag_frames < 1) fail("integrator_gain_limit: the lag must be at least 1 frame (got {})", lag_frames);
  return 2.0 * std::sin(std::numbers::pi / (2.0 * (2.0 * lag_frames - 1.0)));
}

}  // namespace aorl::stats
